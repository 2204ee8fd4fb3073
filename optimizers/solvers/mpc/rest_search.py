"""The replanner's search over the rest of a plan (:mod:`optimizers.solvers.mpc.solver`).

From a warm start (the plan in hand, shifted), a first-improvement descent over
``receding``'s neighbourhood (:func:`~optimizers.solvers.receding.neighbours`: ``block``
genes changed, shifts of up to ``shift``), ``batch_size`` unseen neighbours at a time,
kicked (a run of ``kick`` genes redrawn) from the best rest when a local optimum's
neighbourhood is all seen, until ``budget`` candidates are costed (and, with a rescue, more
while the best found is in trouble). The first batch is the
warm start and the other PSCs for the gene applied now, so the cost of keeping the plan is
always known. The costs come from the caller (the prediction on the identified arm, or on
the verify members when the guard fired); the draws from its generator.
:func:`search_elsewhere` is the same search from other starts, for a replanning whose
best rest is lost (``lost_rescue``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from types import SimpleNamespace

import numpy as np

from optimizers.solvers.mpc.settings import MPCSettings
from optimizers.solvers.receding import neighbours

__all__ = ["search_elsewhere", "search_rest"]


def search_rest(
    costs_of: Callable[[np.ndarray], np.ndarray],
    warm,
    budget: int,
    n_controllers: int,
    settings: MPCSettings,
    rng: np.random.Generator,
    rescue: tuple[int, float] = (0, math.inf),
) -> tuple[np.ndarray, float, float]:
    """``(rest, its cost, the cost of warm)``: the best rest found from ``warm`` with at
    most ``budget`` candidates, ``costs_of(batch)`` the cost of each row of a batch; with
    ``rescue`` = (more, trouble), up to ``more`` candidates more while the best costs at
    least ``trouble``."""
    p, length = n_controllers, len(warm)
    current = np.asarray(warm, dtype=np.int64).copy()
    seen: dict[bytes, float] = {}
    # The first batch: the warm start and the other PSCs for the gene applied now.
    first = [current.copy()]
    for gene in range(p):
        if gene != current[0]:
            changed = current.copy()
            changed[0] = gene
            first.append(changed)
    batch = np.array(first[: max(1, budget)])
    best, best_cost = current, math.inf
    current_cost = math.inf
    space = SimpleNamespace(n_intervals=length, n_controllers=p)
    spent, kicked = 0, False
    while len(batch):
        costs = costs_of(batch)
        if spent == 0:
            warm_cost = float(costs[0])
        spent += len(batch)
        for row, cost in zip(batch, costs, strict=True):
            seen[row.tobytes()] = float(cost)
        i = int(np.argmin(costs))
        if costs[i] < best_cost:
            best, best_cost = batch[i].copy(), float(costs[i])
        if kicked or costs[i] < current_cost:  # first improvement (or the kicked start)
            current, current_cost, kicked = batch[i].copy(), float(costs[i]), False
        # In trouble (the best costs at least rescue[1]) the search goes on, up to rescue[0]
        # candidates more.
        limit = budget + rescue[0] if best_cost >= rescue[1] else budget
        if spent >= limit:
            break
        batch = _next_batch(space, current, seen, limit - spent, settings, rng)
        if not len(batch):  # a local optimum whose neighbourhood is all seen: kick
            batch, kicked = _kicked(best, seen, limit - spent, p, settings, rng), True
    return best, best_cost, warm_cost


def search_elsewhere(
    costs_of: Callable[[np.ndarray], np.ndarray],
    other: np.ndarray,
    found: tuple[np.ndarray, float],
    budget: int,
    n_controllers: int,
    settings: MPCSettings,
    rng: np.random.Generator,
) -> tuple[np.ndarray, float]:
    """``(rest, its cost)``: the better of ``found`` (a rest and its cost) and the best rest
    of a search with ``budget`` candidates in all from the cheapest start, the starts being
    ``other`` (a rest) and each PSC held to the horizon, costed first."""
    held = np.repeat(np.arange(n_controllers)[:, None], len(other), axis=1)
    starts = np.vstack([np.asarray(other, dtype=np.int64)[None, :], held])[:budget]
    costs = costs_of(starts)
    i = int(np.argmin(costs))
    best, best_cost = (starts[i], float(costs[i])) if costs[i] < found[1] else found
    if budget > len(starts):
        rest, cost, _ = search_rest(costs_of, starts[i], budget - len(starts), n_controllers,
                                    settings, rng)  # fmt: skip
        if cost < best_cost:
            best, best_cost = rest, cost
    return best.copy(), best_cost


def _next_batch(space, current, seen, room: int, settings: MPCSettings, rng) -> np.ndarray:
    """Up to ``batch_size`` (and ``room``) unseen neighbours of ``current``, shuffled."""
    if space.n_intervals == 0:
        return np.zeros((0, 0), dtype=np.int64)
    moves = neighbours(current, space.n_controllers, block=settings.block,
                       shift=settings.shift)  # fmt: skip
    if len(moves) == 0:
        return moves
    moves = moves[np.array([row.tobytes() not in seen for row in moves])]
    rng.shuffle(moves)
    return moves[: min(settings.batch_size, room)]


def _kicked(best, seen, room: int, n_controllers: int, settings: MPCSettings,
            rng) -> np.ndarray:  # fmt: skip
    """A copy of ``best`` with a run of ``kick`` genes redrawn (a few tries for an
    unseen one); empty if none is found."""
    length = min(settings.kick, len(best))
    for _ in range(8):
        start = best.copy()
        first = int(rng.integers(0, len(best) - length + 1))
        start[first : first + length] = rng.integers(0, n_controllers, length)
        if start.tobytes() not in seen and room > 0:
            return start[None, :]
    return np.zeros((0, len(best)), dtype=np.int64)
