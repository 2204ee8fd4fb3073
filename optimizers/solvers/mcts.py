"""Monte Carlo tree search over the switching tree: the solver ``mcts``.

What it is
    UCT (Kocsis and Szepesvari 2006) on the tree of PSC choices: the root is the empty
    sequence, a node at depth d a prefix of d genes, its P children the prefixes one gene
    longer, the leaves at depth K whole sequences. A baseline the field expects for
    sequential decisions (docs/solvers.md, "The built-in solvers"); it knows nothing of the
    problem but the scores of whole rollouts.

The algorithm (one iteration)
    1. *Selection*: from the root, go to the child of highest UCT value
       v + c sqrt(ln N / n) (N, n: the visits of the node and of the child) until a node
       whose children have not been made yet.
    2. *Expansion*: make all P children of that node at once (the branching factor is P,
       3 on every three-link scenario: no progressive widening is needed).
    3. *Simulation*: complete each child's prefix to a whole sequence ``rollouts`` ways,
       all P x ``rollouts`` of them scored in one
       :meth:`~optimizers.solvers.base.Problem.evaluate` call. The completions are: hold the
       prefix's last PSC to the end; the rest of the best sequence found so far (so that a
       good tail is never lost, as in ``receding``); and uniformly random genes for the
       others.
    4. *Backpropagation*: each child, and every node up to the root, adds its visits and
       keeps the *best* score under it (a max backup: the problem is deterministic and
       one-player, and a node is worth the best sequence it leads to, not the mean of random
       completions that a search would never keep).

    *Scale-free values*: a node's value v is the fraction of all the scores seen so far
    that are worse than its best score, a rank in [0, 1] computed at selection time from
    one sorted list. Ranks need no knowledge of the energy scale, and a failure (scored
    30-500x a completed rollout, :mod:`ua_env.physics.outcome`) does not squash the
    differences between completed rollouts as a min-max normalisation would.

    A node whose subtree has been scored in full (every whole sequence under it) is closed
    and never selected again; when the root closes (a tiny problem) the search stops.

    *Restarts*: with ``restarts`` = R > 0 the budget is shared by R + 1 independent trees
    (:mod:`optimizers.solvers.restarts`), each with an equal share of what is left when it
    starts. A restart's tree is grown from an empty root, its ranks from its own scores and
    its best's tail from its own best; it starts from ``initial`` new random sequences
    without the constants, and its hold completions hold a random PSC (``random_holds``).
    Selection is deterministic and the constants' best sets the first tails, so the
    seeds hardly diversify the search; restarts were meant to. Measured on validation
    seeds 100-104 of ``four-segment`` (before moved tails): R = 2 reached the goal in 0 of
    5 runs, as R = 0 did, so the default stays R = 0 and moved tails are the fix.

    Whole sequences are scored through ``problem.evaluate`` (one rollout each): stepping
    the tree's shared prefixes once (``ua_env.advance_states``) would make an evaluation
    cheaper in seconds but not in the budget, which counts rollouts.

Settings (constructor arguments; each checked, a bad one is a one-line ValueError)
    exploration: c of the UCT rule (default 0.25; values are ranks in [0, 1] with a max
        backup, so the best child's v is near 1 and the others' spread over [0, 1]).
        Before ``moved_tails`` the default was 0.5 (measured on last-passage at a budget
        of 2 000, 2 seeds: c = 0.2 went deep too early, one seed 1.55x the best known,
        c = 1 spread over the first intervals, 1.13-1.23x, 0.5 gave 1.03-1.05x). With
        moved tails, on validation seeds 100-104 of ``four-segment``: c = 0.5 reaches the
        goal in 0 of 5 runs (0.05-0.18 rad off), 0.25 in 4 of 5, 0.15 in 2 of 3.
    initial: random sequences scored first, beside the P constants (default 32): the
        best's tail then starts from a good sequence, and the ranks from a spread of scores.
    rollouts: completions scored per new child (default 4: the hold, the best's tail and
        two moved tails; at least 1, the hold).
    moved_tails: whether completions beyond the first two are the best's tail changed by
        one random move of ``annealing`` (:func:`optimizers.solvers.annealing.propose`:
        a single gene, a block or a shift, with its default sizes and weights; default
        True). Uniformly random genes, the completions before (False), mostly fail on a
        scenario with P = 6 PSCs, and a search that sees only holds, the best's tail and
        failures ends where the holds lead: every seed of ``four-segment`` at one plan
        0.48 rad off the goal (validation seeds 100-104: 4 of 5 at that plan, none
        reaching the goal); moved tails search around the best as a local search does.
    random_tails: with ``moved_tails`` False, whether completions beyond the first two
        draw random genes (default True); False repeats the hold and the best's tail only.
    restarts: trees after the first, sharing the budget (default 0: one tree, the search
        before restarts existed, bit for bit).
    polish: the share of the budget kept for ``receding``'s iterated local search from
        the best at the end (:func:`~optimizers.solvers.restarts.polish_best`; 0 <= polish
        < 1, default 0.2 since 2026-12-24; 0: none, the tree before, bit for bit). The tree
        finds a prefix near the goal, the descent finishes its tail: on validation seeds
        100-109 of ``four-segment`` 0.2 reached the goal in 8 of 10 runs, 0 in 6; on the
        other board scenarios (seeds 100-101) and outside the suite it lost no run and
        lowered E (x 0.974 and x 0.920, docs/solvers.md).
    stall_restart: evaluations in a row without a better best of the tree after which the
        tree ends and a new one starts on what is left (the ``stall_after`` of
        :func:`~optimizers.solvers.restarts.rounds`, as ``nevergrad``'s ``restart_after``),
        or None (default: trees end only with their share). On validation seeds 100-104
        of ``four-segment`` the default reached the goal in 4 of 5 runs, 2 of 5 at S = 1 000
        (docs/solvers.md).
    random_holds: whether the hold completion of a restart's tree holds a PSC drawn at
        random instead of the prefix's last (default True: holding the last, every tree
        would soon follow the first tree's path, whose sequences cost nothing the second
        time, and spend its share on the random tails alone).
    failed_prefixes: a sequence that starts with the genes of a rollout that failed within
        them is scored from memory at no cost
        (:attr:`optimizers.solvers.base.Solver.failed_prefixes`; default False: the search
        before it, bit for bit). On validation seeds 100-109 of ``four-segment`` it
        reached the goal in 6 of 10 runs either way (docs/solvers.md).

Every random choice comes from ``problem.rng``, so a seed repeats a run; the budget is spent
exactly (the last batch is cut to what is left).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from optimizers.solvers.annealing import SimulatedAnnealing, propose
from optimizers.solvers.base import Problem, Solver
from optimizers.solvers.registry import register_solver
from optimizers.solvers.restarts import Round, check_polish, polish_best, rounds
from ua_env.io.checks import check_bool, check_int, check_number

__all__ = ["MonteCarloTreeSearch"]


#: The moves of ``moved_tails``: annealing's, with its default sizes and weights.
_DEFAULT_MOVES = SimulatedAnnealing()
_MOVES = dict(
    block=_DEFAULT_MOVES.block,
    shift=_DEFAULT_MOVES.shift,
    weights=np.array(_DEFAULT_MOVES.move_weights) / sum(_DEFAULT_MOVES.move_weights),
)


@dataclass
class _Node:
    prefix: np.ndarray
    parent: _Node | None = None
    children: list[_Node] | None = None
    visits: int = 0
    best: float = math.inf
    closed: bool = False


@register_solver
class MonteCarloTreeSearch(Solver):
    """UCT over prefixes of PSC choices, with rank-normalised max-backup values; see the
    module docstring (:mod:`optimizers.solvers.mcts`) for the algorithm and settings."""

    name = "mcts"
    #: what a leaderboard row from before these settings existed ran with (``stale_settings``)
    ADDED_SETTINGS: ClassVar[dict[str, Any]] = {"failed_prefixes": False}

    def __init__(
        self,
        *,
        exploration: float = 0.25,
        rollouts: int = 4,
        random_tails: bool = True,
        initial: int = 32,
        restarts: int = 0,
        random_holds: bool = True,
        moved_tails: bool = True,
        polish: float = 0.2,
        stall_restart: int | None = None,
        failed_prefixes: bool = False,
    ):
        self.exploration = check_number("exploration", exploration, minimum=0)
        self.rollouts = check_int("rollouts", rollouts, minimum=1)
        if not isinstance(random_tails, bool):
            raise ValueError(f"random_tails must be true or false, got {random_tails!r}")
        self.random_tails = random_tails
        self.initial = check_int("initial", initial, minimum=0)
        self.restarts = check_int("restarts", restarts, minimum=0)
        if not isinstance(random_holds, bool):
            raise ValueError(f"random_holds must be true or false, got {random_holds!r}")
        self.random_holds = random_holds
        if not isinstance(moved_tails, bool):
            raise ValueError(f"moved_tails must be true or false, got {moved_tails!r}")
        self.moved_tails = moved_tails
        self.polish = check_polish(polish)
        self.stall_restart = (
            None if stall_restart is None
            else check_int("stall_restart", stall_restart, minimum=1)
        )  # fmt: skip
        self.failed_prefixes = check_bool("failed_prefixes", failed_prefixes, error=ValueError)

    def default_budget(self, scenario) -> int:
        return 5_000

    def _completions(self, problem: Problem, tree: Round, prefix: np.ndarray) -> np.ndarray:
        """``rollouts`` whole sequences that start with ``prefix`` (distinct rows); the
        best's tail is that of the best sequence of ``tree``'s round."""
        k, p, d = problem.n_intervals, problem.n_controllers, len(prefix)
        rows = np.empty((self.rollouts, k), dtype=np.int64)
        rows[:, :d] = prefix
        if tree.index and self.random_holds:  # a restart's tree: hold a random PSC
            rows[0, d:] = problem.rng.integers(0, p)
        else:
            rows[0, d:] = prefix[-1] if d else 0
        for r in range(1, self.rollouts):
            if r == 1 and tree.best_sequence is not None:
                rows[r, d:] = tree.best_sequence[d:]
            elif self.moved_tails and tree.best_sequence is not None and d < k:
                rows[r, d:] = propose(tree.best_sequence[d:], problem.rng, p, **_MOVES)
            elif self.random_tails:
                rows[r, d:] = problem.rng.integers(0, p, size=k - d)
            else:
                rows[r, d:] = rows[r % 2, d:]
        return np.unique(rows, axis=0) if d < k else rows[:1]

    def _search(self, problem: Problem) -> dict[str, Any]:
        totals = {"iterations": 0, "nodes": 0, "tree_closed": False, "trees": 0}
        bests = []
        reserve = round(self.polish * problem.remaining)
        for tree in rounds(problem, self.restarts, reserve, self.stall_restart):
            iterations, nodes, closed = self._tree(problem, tree)
            bests.append(tree.best_score)
            totals["iterations"] += iterations
            totals["nodes"] += nodes
            totals["trees"] += 1
            if closed:  # every sequence is scored: a new tree would find nothing new
                totals["tree_closed"] = True
                break
        if self.polish and problem.remaining > 0 and not totals["tree_closed"]:
            # receding's iterated local search from the best, on the reserved evaluations
            totals["polish_improvements"] = polish_best(problem)
        return {**totals, "round_bests": bests}

    def _tree(self, problem: Problem, tree: Round) -> tuple[int, int, bool]:
        """One tree over ``tree``'s share of the budget (all of it without restarts):
        (iterations, nodes made, whether its root closed)."""
        k, p = problem.n_intervals, problem.n_controllers
        root = _Node(prefix=np.zeros(0, dtype=np.int64))
        seen: list[float] = []  # every score evaluated, sorted: the ranks of the values
        scored: set[bytes] = set()  # the sequences behind them
        iterations = nodes = 0

        def value(node: _Node) -> float:
            if not seen or not math.isfinite(node.best):
                return 0.0
            worse = len(seen) - bisect.bisect_right(seen, node.best)
            return worse / len(seen)

        # The constants and `initial` random sequences first: the best's tail then starts
        # from a good sequence, and the ranks from a spread of scores. A restart's tree
        # draws random ones only: the constants would give every tree the same best tail.
        if tree.index == 0:
            first = np.concatenate([
                np.repeat(np.arange(p)[:, None], k, axis=1),
                problem.rng.integers(0, p, size=(self.initial, k)),
            ])  # fmt: skip
        else:
            first = problem.rng.integers(0, p, size=(max(self.initial, 1), k))
        first = first[: tree.remaining]
        for row, score in zip(first, tree.evaluate(first), strict=True):
            if row.tobytes() not in scored:
                scored.add(row.tobytes())
                bisect.insort(seen, float(score))
        while tree.remaining > 0 and not root.closed:
            # 1. Selection.
            node = root
            while node.children is not None:
                open_children = [c for c in node.children if not c.closed]
                log_n = math.log(max(node.visits, 1))
                node = max(
                    open_children,
                    key=lambda c: value(c) + self.exploration * math.sqrt(log_n / max(c.visits, 1)),
                )
            # 2. Expansion (a leaf at depth K is a whole sequence: it is its own child).
            depth = len(node.prefix)
            if depth == k:
                children = [node]
            else:
                node.children = children = [
                    _Node(prefix=np.append(node.prefix, g), parent=node) for g in range(p)
                ]
                nodes += p
            # 3. Simulation: every child's completions in one batch, cut to the budget.
            groups = [self._completions(problem, tree, c.prefix) for c in children]
            batch = np.concatenate(groups)
            owner = np.repeat(np.arange(len(children)), [len(g) for g in groups])
            if len(batch) > tree.remaining:
                keep = np.arange(len(batch)) < tree.remaining
                batch, owner = batch[keep], owner[keep]
            scores = tree.evaluate(batch)
            iterations += 1
            for row, score in zip(batch, scores, strict=True):
                key = row.tobytes()
                if key not in scored:
                    scored.add(key)
                    bisect.insort(seen, float(score))
            # 4. Backpropagation.
            for i, child in enumerate(children):
                mine = scores[owner == i]
                if mine.size:
                    child.best = min(child.best, float(mine.min()))
                    child.visits += int(mine.size)
                if len(child.prefix) == k:
                    child.closed = True
            up = node if depth < k else node.parent
            total, best = len(scores), float(scores.min())
            while up is not None:
                up.visits += total
                up.best = min(up.best, best)
                if up.children is not None and all(c.closed for c in up.children):
                    up.closed = True
                up = up.parent
        return iterations, nodes, root.closed
