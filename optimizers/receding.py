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
Then *polish*: local search over single-gene changes (all K (P - 1) neighbours in one
batch, move to the best, repeat) until no change improves; then, with what is left of the
budget, *iterated* local search: redraw a few random genes of the best sequence and descend
again from there (the run's seeded generator picks them). Scores are the penalised scores
of :mod:`ua_env.outcome`; every distinct sequence costs one evaluation (repeats are free,
see :meth:`optimizers.base.Problem.evaluate`).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from optimizers.base import BudgetExhausted, Problem, Solver
from optimizers.registry import register_solver

__all__ = ["RecedingHorizon"]


@register_solver
class RecedingHorizon(Solver):
    """Receding-horizon enumeration with a whole-rollout lookahead, then local search.

    Args:
        horizon: intervals enumerated at each step (P^horizon candidates per window).
        beam_width: prefixes kept from one interval to the next (1: greedy).
        polish: run the local search after the receding pass.
        block: longest run of consecutive intervals the local search sets at once.
        restarts: iterated-local-search rounds after the first descent (budget allowing).
        kick: genes redrawn at random to start each round.
    """

    name = "receding"

    def __init__(
        self,
        horizon: int = 2,
        *,
        beam_width: int = 3,
        polish: bool = True,
        block: int = 1,
        restarts: int = 50,
        kick: int = 3,
    ):
        for label, value in (
            ("horizon", horizon),
            ("beam_width", beam_width),
            ("block", block),
            ("kick", kick),
        ):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{label} must be a positive integer, got {value!r}")
        self.horizon = horizon
        self.beam_width = beam_width
        self.block = block
        self.polish = bool(polish)
        if isinstance(restarts, bool) or not isinstance(restarts, int) or restarts < 0:
            raise ValueError(f"restarts must be a non-negative integer, got {restarts!r}")
        self.restarts = restarts
        self.kick = kick

    def default_budget(self, scenario) -> int:
        return 5_000

    def _search(self, problem: Problem) -> dict[str, Any]:
        k, p = problem.n_intervals, problem.n_controllers
        beam = [np.zeros(0, dtype=np.int64)]  # the fixed prefixes under consideration
        for j in range(k):
            width = min(self.horizon, k - j)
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
                f"{p ** min(self.horizon, k)} candidates (P^horizon): give a larger budget or "
                "a smaller horizon"
            )
        improvements = self._polish(problem) if self.polish else 0
        return {
            "horizon": self.horizon,
            "beam_width": self.beam_width,
            "polish_improvements": improvements,
        }

    def _neighbours(self, problem: Problem, current: np.ndarray) -> np.ndarray:
        """Every block of 1 .. ``block`` consecutive intervals of ``current`` set to one PSC.

        Blocks longer than one let a PSC be held longer or shorter, which single-gene
        changes cannot do without passing through worse sequences.
        """
        neighbours = {}
        for length in range(1, self.block + 1):
            for start in range(problem.n_intervals - length + 1):
                for gene in range(problem.n_controllers):
                    neighbour = current.copy()
                    neighbour[start : start + length] = gene
                    neighbours[neighbour.tobytes()] = neighbour
        neighbours.pop(current.tobytes(), None)
        return np.array(list(neighbours.values()))

    def _descend(self, problem: Problem, start: np.ndarray, score: float) -> int:
        """Best-improvement local search from ``start`` (whose score is ``score``).

        Returns the number of improving moves; stops at a local optimum or when the budget
        cannot pay for the next neighbourhood.
        """
        moves = 0
        current = start
        while True:
            batch = self._neighbours(problem, current)
            if len(batch) == 0 or len(batch) > problem.remaining:
                return moves
            scores = problem.evaluate(batch)
            best = int(np.argmin(scores))
            if scores[best] >= score:
                return moves
            current, score = batch[best], float(scores[best])
            moves += 1

    def _polish(self, problem: Problem) -> int:
        """Local search from the best sequence, then iterated local search with the rest
        of the budget: kick the best sequence (``kick`` random genes redrawn) and descend
        from there, ``restarts`` times at most."""
        moves = self._descend(problem, problem.best_sequence, problem.best_score)
        for _ in range(self.restarts):
            if problem.remaining < self.kick:
                break
            start = problem.best_sequence.copy()
            genes = problem.rng.choice(problem.n_intervals, size=self.kick, replace=False)
            start[genes] = problem.rng.integers(0, problem.n_controllers, size=self.kick)
            try:
                (score,) = problem.evaluate(start[None, :])
            except BudgetExhausted:
                break
            moves += self._descend(problem, start, float(score))
        return moves
