"""The variation operators of the GA (:mod:`optimizers.solvers.ga`).

DEAP's own operators draw from the global :mod:`random` generator, so the three here are
DEAP's, rewritten to take the run's own ``random.Random``: they make the same draws in the
same order (``tests/test_ga.py`` checks them against DEAP's). :func:`make_novel` is the
GA's ``novel_offspring`` step: children that repeat a scored sequence are mutated again.
"""

from __future__ import annotations

import random
from collections.abc import Callable
from operator import attrgetter

import numpy as np

from optimizers.solvers.base import Problem

__all__ = [
    "NOVELTY_TRIES",
    "make_novel",
    "mutate_uniform_int",
    "select_tournament",
    "two_point_crossover",
]

#: Most extra mutations ``novel_offspring`` gives one child to make it a sequence not yet
#: scored; a child still scored before after them is kept as it is (and costs nothing).
NOVELTY_TRIES = 20


def two_point_crossover(rng: random.Random, ind1: list, ind2: list) -> tuple[list, list]:
    """Swap the genes between two cut points (DEAP's ``cxTwoPoint``), in place."""
    size = min(len(ind1), len(ind2))
    cut1 = rng.randint(1, size)
    cut2 = rng.randint(1, size - 1)
    if cut2 >= cut1:
        cut2 += 1
    else:
        cut1, cut2 = cut2, cut1
    ind1[cut1:cut2], ind2[cut1:cut2] = ind2[cut1:cut2], ind1[cut1:cut2]
    return ind1, ind2


def mutate_uniform_int(
    rng: random.Random, individual: list, low: int, up: int, indpb: float
) -> tuple[list]:
    """Redraw each gene uniformly in [low, up] with probability ``indpb``
    (DEAP's ``mutUniformInt``), in place."""
    for i in range(len(individual)):
        if rng.random() < indpb:
            individual[i] = rng.randint(low, up)
    return (individual,)


def select_tournament(rng: random.Random, individuals: list, k: int, tournsize: int) -> list:
    """k winners of tournaments among ``tournsize`` random aspirants (DEAP's
    ``selTournament``)."""
    chosen = []
    for _ in range(k):
        aspirants = [rng.choice(individuals) for _ in range(tournsize)]
        chosen.append(max(aspirants, key=attrgetter("fitness")))
    return chosen


def make_novel(mutate: Callable[[list], tuple], problem: Problem, offspring: list) -> None:
    """Mutate each child that repeats a sequence ``problem`` scored before, or an earlier
    child of the same generation, again (``mutate``, the GA's mutation in place), until it
    is new or :data:`NOVELTY_TRIES` mutations are spent, so that a converged population's
    generation still scores about as many new sequences as it has children. In place, each
    changed child's fitness deleted; the extra draws come from the run's generator, so a
    run is still a pure function of its seed."""
    taken: set[bytes] = set()
    for ind in offspring:
        for _ in range(NOVELTY_TRIES):
            key = np.asarray(ind, dtype=np.int64).tobytes()
            if key not in taken and not problem.is_scored(ind):
                break
            mutate(ind)
            del ind.fitness.values
        taken.add(np.asarray(ind, dtype=np.int64).tobytes())
