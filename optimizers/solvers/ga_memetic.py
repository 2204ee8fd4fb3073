"""The memetic parts of the GA (:mod:`optimizers.solvers.ga`): the structured plans of its
initial population and the descent of its memetic step."""

from __future__ import annotations

import random

import numpy as np

from optimizers.solvers.base import Problem
from optimizers.solvers.receding import neighbours

__all__ = ["LOCAL_BATCH", "MAX_SEEDED_SWITCHES", "descend", "structured_plan"]

#: Most switches in a structured plan of the initial population (one PSC held per block).
MAX_SEEDED_SWITCHES = 3
#: Neighbours the memetic descent scores per batch (as ``receding``'s default batch_size).
LOCAL_BATCH = 16


def structured_plan(rng: random.Random, n_intervals: int, n_controllers: int) -> list[int]:
    """A few-switch plan: 0 .. :data:`MAX_SEEDED_SWITCHES` switch times drawn at random,
    and one PSC drawn for each block between them (a neighbour block's PSC excluded)."""
    switches = rng.randint(0, min(MAX_SEEDED_SWITCHES, n_intervals - 1))
    times = sorted(rng.sample(range(1, n_intervals), switches)) + [n_intervals]
    plan, gene, start = [], None, 0
    for end in times:
        choices = [c for c in range(n_controllers) if c != gene] or [0]
        gene = rng.choice(choices)
        plan += [gene] * (end - start)
        start = end
    return plan


def descend(problem: Problem, current: list, score: float, rng: random.Random):
    """First-improvement descent over ``receding``'s neighbourhood
    (:func:`~optimizers.solvers.receding.neighbours`: single-gene changes and shifts of
    up to 3 genes), shuffled with the run's generator and scored :data:`LOCAL_BATCH` at
    a time, down to a local optimum or until a batch does not fit in the budget.
    Neighbours scored before are free, so a local optimum costs nothing the next time.
    Returns the sequence it ends on and its score."""
    while True:
        batch = neighbours(np.asarray(current), problem.n_controllers, block=1, shift=3)
        order = list(range(len(batch)))
        rng.shuffle(order)
        batch = batch[order]
        for first in range(0, len(batch), LOCAL_BATCH):
            part = batch[first : first + LOCAL_BATCH]
            if len(part) > problem.remaining:
                return current, score
            scores = problem.evaluate(part)
            best = int(np.argmin(scores))
            if scores[best] < score:
                current, score = part[best].tolist(), float(scores[best])
                break
        else:
            return current, score
