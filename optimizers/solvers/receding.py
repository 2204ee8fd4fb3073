"""Receding-horizon search, then local search: the solver ``receding``.

Interval by interval, the search fixes the sequence from the start:

1. with the first j genes fixed, every continuation of the next ``horizon`` intervals
   (P^horizon of them) is completed to a whole sequence by a *tail* and evaluated, all
   in one :func:`ua_env.simulate_batch` call (rollouts always run the whole horizon, so a
   continuation is judged by where it leads, not only by its next few intervals);
2. the first gene of the best of them is fixed, and the window moves on by one interval.
   With ``beam_width`` B > 1 the B best distinct prefixes are kept instead of one.

The tail of a candidate holds its last PSC to the end; if an earlier window found a better
whole sequence, its genes serve as the tail instead, so the search never loses what it has.
Then *polish*: a local search from the best sequence, then, with what is left of the
budget, an *iterated* local search: redraw a short run of genes of the best sequence (the
run's seeded generator picks where and what) and descend again from there. The
neighbourhood of a sequence is every single-gene change, every block of up to ``block``
consecutive genes set to one PSC, and every *shift* of up to ``shift`` consecutive genes by
one interval (earlier or later), which moves the switches between them in time together.
The descent is first-improvement: the neighbourhood in a random order, ``batch_size``
neighbours per batch, moving to the best of the first batch that improves on the current
sequence; so a descent after a kick costs tens of evaluations rather than the whole
neighbourhood per move, and the budget pays for many restarts. Scores are the penalised
scores of :mod:`ua_env.physics.outcome`; every distinct sequence costs one evaluation (repeats are
free, see :meth:`optimizers.solvers.base.Problem.evaluate`).
"""

from __future__ import annotations

import itertools
from typing import Any, ClassVar

import numpy as np

from optimizers.solvers.base import BudgetExhausted, Problem, Solver
from optimizers.solvers.registry import register_solver
from ua_env.io.checks import check_bool, check_int

__all__ = ["RecedingHorizon", "neighbours"]


def neighbours(sequence, n_controllers: int, *, block: int = 1, shift: int = 3) -> np.ndarray:
    """The local search's moves from ``sequence`` (K PSC indices): a (N, K) array of the
    distinct neighbours, ``sequence`` itself left out (empty, shape (0, K), if K = 0).

    Every block of 1 .. ``block`` consecutive intervals set to one of the
    ``n_controllers`` PSCs (length 1: the single-gene changes), and every run of
    1 .. ``shift`` consecutive genes moved one interval earlier (the gene just before the
    run is deleted, the run's last gene repeated after it) or later (the run's first gene
    repeated before it, the gene just after it deleted). Blocks let a PSC be held longer
    or shorter, shifts move several switches in time at once: neither can be done by
    single-gene changes without passing through worse sequences. Used by ``receding``'s
    polish and by ``mpc``'s replanner (:mod:`optimizers.solvers.mpc.solver`); the order is fixed
    (blocks by length, start and PSC, then shifts), callers shuffle.

    >>> neighbours([0, 1], 2, block=1, shift=0).tolist()
    [[1, 1], [0, 0]]
    """
    current = np.asarray(sequence, dtype=np.int64)
    k = current.shape[0]
    found = {}
    for length in range(1, block + 1):
        for start in range(k - length + 1):
            for gene in range(n_controllers):
                neighbour = current.copy()
                neighbour[start : start + length] = gene
                found[neighbour.tobytes()] = neighbour
    for length in range(1, shift + 1):
        for start in range(k - length):
            earlier = current.copy()  # genes start+1 .. start+length one interval earlier
            earlier[start : start + length] = current[start + 1 : start + length + 1]
            later = current.copy()  # genes start .. start+length-1 one interval later
            later[start + 1 : start + length + 1] = current[start : start + length]
            found[earlier.tobytes()] = earlier
            found[later.tobytes()] = later
    found.pop(current.tobytes(), None)
    if not found:
        return np.zeros((0, k), dtype=np.int64)
    return np.array(list(found.values()))


@register_solver
class RecedingHorizon(Solver):
    """Receding-horizon enumeration with a whole-rollout lookahead, then local search.

    Args:
        horizon: intervals enumerated at each step (P^horizon candidates per window).
            None: the longest horizon whose receding pass fits in ``pass_budget``.
        pass_budget: the most evaluations the receding pass may cost, estimated as
            2 beam_width K P^horizon (two tails per candidate), when ``horizon`` is None.
        beam_width: prefixes kept from one interval to the next (1: greedy).
        polish: run the local search after the receding pass.
        block: longest run of consecutive intervals the local search sets to one PSC.
        shift: longest run of consecutive intervals the local search shifts by one
            interval (0: no shift moves).
        batch_size: neighbours evaluated per batch of the first-improvement descent;
            None evaluates the whole neighbourhood at once (best improvement).
        restarts: iterated-local-search rounds after the first descent, at most (the
            budget usually ends them first).
        kick: length of the run of consecutive genes redrawn to start each round.
        failed_prefixes: score a sequence that starts with the genes of a failed rollout
            from memory, at no cost (:attr:`optimizers.solvers.base.Solver.failed_prefixes`;
            the default since 2026-12-25, chosen on validation seeds: docs/solvers.md,
            "receding" takes failed_prefixes; False: the search before it, bit for bit).
    """

    name = "receding"
    #: what a leaderboard row from before these settings existed ran with (``stale_settings``)
    ADDED_SETTINGS: ClassVar[dict[str, Any]] = {"failed_prefixes": False}

    def __init__(
        self,
        horizon: int | None = None,
        *,
        pass_budget: int = 1_250,
        beam_width: int = 3,
        polish: bool = True,
        block: int = 1,
        shift: int = 3,
        batch_size: int | None = 16,
        restarts: int = 10_000,
        kick: int = 3,
        failed_prefixes: bool = True,
    ):
        checks = [
            ("pass_budget", pass_budget, 1),
            ("beam_width", beam_width, 1),
            ("block", block, 1),
        ]
        if horizon is not None:
            checks.append(("horizon", horizon, 1))
        checks += [("shift", shift, 0), ("restarts", restarts, 0), ("kick", kick, 1)]
        if batch_size is not None:
            checks.append(("batch_size", batch_size, 1))
        for label, value, low in checks:
            check_int(label, value, minimum=low)
        self.horizon = horizon
        self.pass_budget = pass_budget
        self.beam_width = beam_width
        self.block = block
        self.polish = bool(polish)
        self.shift = shift
        self.batch_size = batch_size
        self.restarts = restarts
        self.kick = kick
        self.failed_prefixes = check_bool("failed_prefixes", failed_prefixes, error=ValueError)

    def default_budget(self, scenario) -> int:
        return 5_000

    def horizon_for(self, n_intervals: int, n_controllers: int) -> int:
        """The horizon of the receding pass: ``horizon``, or if None the longest one (at
        least 1) whose pass, 2 beam_width K P^horizon evaluations at most, fits in
        ``pass_budget``. With the defaults: 2 on the paper scenario (K = 20, P = 3: 1 080),
        1 on ``paper-k50`` (K = 50: 900, where horizon 2 would cost 2 700)."""
        if self.horizon is not None:
            return self.horizon
        horizon = 1
        while horizon < n_intervals and (
            2 * self.beam_width * n_intervals * n_controllers ** (horizon + 1) <= self.pass_budget
        ):
            horizon += 1
        return horizon

    def _search(self, problem: Problem) -> dict[str, Any]:
        k, p = problem.n_intervals, problem.n_controllers
        horizon = self.horizon_for(k, p)
        beam = [np.zeros(0, dtype=np.int64)]  # the fixed prefixes under consideration
        for j in range(k):
            width = min(horizon, k - j)
            windows = np.array(list(itertools.product(range(p), repeat=width)), dtype=np.int64)
            blocks = []
            for prefix in beam:
                block = np.empty((len(windows), k), dtype=np.int64)
                block[:, :j] = prefix
                block[:, j : j + width] = windows
                # Tail: hold the window's last PSC; the best sequence so far is offered too.
                block[:, j + width :] = windows[:, -1:]
                blocks.append(block)
                if problem.best_sequence is not None and j + width < k:
                    with_best = block.copy()
                    with_best[:, j + width :] = problem.best_sequence[j + width :]
                    blocks.append(with_best)
            candidates = np.concatenate(blocks)
            if len(np.unique(candidates, axis=0)) > problem.remaining:
                break
            scores = problem.evaluate(candidates)
            # The next beam: the best distinct prefixes one gene longer.
            beam, seen = [], set()
            for row in np.argsort(scores, kind="stable"):
                prefix = candidates[row, : j + 1]
                key = prefix.tobytes()
                if key not in seen:
                    seen.add(key)
                    beam.append(prefix.copy())
                    if len(beam) == self.beam_width:
                        break
        if problem.best_sequence is None:  # not even the first window fitted the budget
            raise ValueError(
                f"a budget of {problem.budget} evaluations cannot pay for the first window of "
                f"{p ** min(horizon, k)} candidates (P^horizon): give a larger budget or "
                "a smaller horizon"
            )
        improvements = self._polish(problem) if self.polish else 0
        return {
            "horizon": horizon,
            "beam_width": self.beam_width,
            "polish_improvements": improvements,
        }

    def _descend(self, problem: Problem, start: np.ndarray, score: float) -> int:
        """First-improvement local search from ``start`` (whose score is ``score``).

        The neighbourhood is shuffled and scored ``batch_size`` at a time; the first batch
        holding a better sequence moves the search to the best of that batch. Returns the
        number of improving moves; stops at a local optimum (a whole neighbourhood without
        improvement) or when the budget is spent.
        """
        moves = 0
        current = start
        while True:
            batch = neighbours(current, problem.n_controllers, block=self.block, shift=self.shift)
            problem.rng.shuffle(batch)
            size = len(batch) if self.batch_size is None else self.batch_size
            for first in range(0, len(batch), size):
                if problem.remaining == 0:
                    return moves
                part = batch[first : first + min(size, problem.remaining)]
                scores = problem.evaluate(part)
                best = int(np.argmin(scores))
                if scores[best] < score:
                    current, score = part[best], float(scores[best])
                    moves += 1
                    break
            else:
                return moves

    def _polish(self, problem: Problem) -> int:
        """Local search from the best sequence, then iterated local search with the rest
        of the budget: kick the best sequence (a run of ``kick`` consecutive genes redrawn)
        and descend from there, ``restarts`` times at most."""
        moves = self._descend(problem, problem.best_sequence, problem.best_score)
        length = min(self.kick, problem.n_intervals)
        for _ in range(self.restarts):
            if problem.remaining == 0:
                break
            start = problem.best_sequence.copy()
            first = int(problem.rng.integers(0, problem.n_intervals - length + 1))
            start[first : first + length] = problem.rng.integers(
                0, problem.n_controllers, size=length
            )
            try:
                (score,) = problem.evaluate(start[None, :])
            except BudgetExhausted:
                break
            moves += self._descend(problem, start, float(score))
        return moves
