"""Baseline solvers: what any planner must beat.

* ``constant``: every PSC held for the whole horizon; the best of them (P evaluations).
* ``random``: uniformly random sequences, in batches, until the budget is spent.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from optimizers.solvers.base import Problem, Solver
from optimizers.solvers.registry import register_solver
from ua_env.io.checks import check_int

__all__ = ["ConstantSolver", "RandomSearch"]


@register_solver
class ConstantSolver(Solver):
    """The best single PSC held throughout: P evaluations, whatever the budget."""

    name = "constant"

    def default_budget(self, scenario) -> int:
        return 1_000

    def _search(self, problem: Problem) -> dict[str, Any]:
        count = min(problem.n_controllers, problem.remaining)
        candidates = np.repeat(np.arange(count)[:, None], problem.n_intervals, axis=1)
        scores = problem.evaluate(candidates)
        return {"scores": {int(c): float(s) for c, s in enumerate(scores)}}


@register_solver
class RandomSearch(Solver):
    """Uniformly random PSC sequences until the budget is spent.

    Args:
        batch_size: sequences per :func:`ua_env.simulate_batch` call.
    """

    name = "random"

    def __init__(self, batch_size: int = 1_000):
        self.batch_size = check_int("batch_size", batch_size, minimum=1)

    def _search(self, problem: Problem) -> dict[str, Any]:
        while problem.remaining > 0:
            size = min(self.batch_size, problem.remaining)
            batch = problem.rng.integers(0, problem.n_controllers, size=(size, problem.n_intervals))
            before = problem.evaluations
            problem.evaluate(batch)
            if problem.evaluations == before:
                # Repeats are free, so on a tiny problem (P^K sequences below the budget) a
                # batch of nothing new means the space is (almost surely) exhausted.
                break
        return {}
