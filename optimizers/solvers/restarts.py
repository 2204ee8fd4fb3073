"""Independent restarts for a solver: the budget shared by several rounds of one search.

A search that has settled in one basin spends the rest of its budget there; on a scenario
whose goal-reaching plans lie elsewhere every seed then ends off the goal (on
``ua-bench-v3``'s ``four-segment`` ``mcts`` ended all five seeds at one plan 0.48 rad off:
docs/solvers.md, "mcts").
``restarts = R`` splits what is left of the budget into R + 1 *rounds*, each a fresh search
of its own share. A :class:`Round` is what a search sees of its round: the evaluations left
to it (:attr:`Round.remaining`, where a search of the whole budget reads
:attr:`Problem.remaining <optimizers.solvers.base.Problem.remaining>`) and the best
sequence *it* has scored (:attr:`Round.best_sequence`: a later round is not pulled back to
an earlier round's basin). The problem still keeps the best of them all, which is the
result; sequences an earlier round scored are answered from memory and cost nothing.

With R = 0 there is one round of the whole budget, whose best is the problem's best: the
search is the one it was before restarts existed, bit for bit.

A round can also end early, when its search has *stalled*: with ``stall_after = S`` a
round whose last S evaluations in a row did not better its own best is over
(:attr:`Round.remaining` is then 0), and what it leaves goes to the rounds after it; once
the R + 1 planned rounds have run, a round that stalled is followed by another with all
that is left, until the budget is spent or a round ends without stalling. ``nevergrad``'s
restarts are this with R = 0 (a fresh optimiser each time its (1+1) strategy has settled);
``annealing`` and ``mcts`` split the budget with R and no stall.

A search can also keep a share of its budget from its rounds (``reserve``) for a *polish*
at the end (:func:`polish_best`): ``receding``'s iterated local search from the best
sequence, a descent that finishes the plan the rounds found (``mcts`` and ``nevergrad``'s
``polish`` setting, :func:`check_polish`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from optimizers.solvers.base import Problem
from optimizers.solvers.receding import RecedingHorizon
from ua_env.io.checks import check_number

__all__ = ["Round", "check_polish", "polish_best", "rounds"]


@dataclass
class Round:
    """One round of a search with restarts: its last evaluation and its own best.

    Attributes:
        problem: the problem under search (its budget and best are the whole run's).
        end: the evaluation count at which the round's share is spent.
        index: 0 for the first round, 1 .. R for the restarts.
        best_score: the lowest score this round has seen (inf before it scores).
        best_sequence: the sequence behind it, or None.
        stall_after: evaluations in a row without a better ``best_score`` that end the
            round (None: only its share ends it).
        stale: evaluations since ``best_score`` last improved (of :meth:`evaluate` calls
            whose best did not better it).
    """

    problem: Problem
    end: int
    index: int = 0
    best_score: float = math.inf
    best_sequence: np.ndarray | None = None
    stall_after: int | None = None
    stale: int = 0

    @property
    def stalled(self) -> bool:
        """Whether ``stall_after`` evaluations in a row have not bettered the round's best."""
        return self.stall_after is not None and self.stale >= self.stall_after

    @property
    def remaining(self) -> int:
        """Evaluations left in this round's share (never more than the problem's; 0 once
        the round has stalled)."""
        if self.stalled:
            return 0
        return min(self.end, self.problem.budget) - self.problem.evaluations

    @property
    def span(self) -> int:
        """Evaluations left in the round, at least 1 (a schedule's denominator)."""
        return max(self.remaining, 1)

    def evaluate(self, sequences) -> np.ndarray:
        """:meth:`Problem.evaluate <optimizers.solvers.base.Problem.evaluate>`, keeping this
        round's best (a repeat of an earlier round's sequence counts for this one too)."""
        rows = np.asarray(sequences)
        before = self.problem.evaluations
        scores = self.problem.evaluate(rows)
        i = int(np.argmin(scores))
        if scores[i] < self.best_score:
            self.best_score, self.best_sequence = float(scores[i]), rows[i].copy()
            self.stale = 0
        else:
            self.stale += self.problem.evaluations - before
        return scores


def rounds(problem: Problem, restarts: int, reserve: int = 0, stall_after: int | None = None):
    """The rounds of a search with ``restarts`` restarts, one at a time: each gets an equal
    share of what is left of the budget when it starts (a round that stops early leaves its
    rest to the later ones), the last round all of it but the last ``reserve`` evaluations
    (kept for what the solver does after its rounds). With ``stall_after`` a round also
    ends once it has stalled (:attr:`Round.stalled`), and a last round that stalled is
    followed by another of all that is left."""
    index = 0
    while True:
        left = problem.remaining - reserve
        if left <= 0:
            return
        share = left // max(restarts + 1 - index, 1)
        if share > 0:
            last = Round(problem=problem, end=problem.evaluations + share, index=index,
                         stall_after=stall_after)  # fmt: skip
            yield last
        if index >= restarts and not last.stalled:
            return
        index += 1


def check_polish(polish) -> float:
    """The ``polish`` setting, the share of the budget kept for :func:`polish_best`, as a
    float (0 <= polish < 1; 0: none); ValueError otherwise."""
    return check_number("polish", polish, minimum=0, below=1)


def polish_best(problem: Problem) -> int:
    """``receding``'s iterated local search (its defaults) from the problem's best sequence,
    on all that is left of the budget; returns the improving moves it made."""
    return RecedingHorizon()._polish(problem)
