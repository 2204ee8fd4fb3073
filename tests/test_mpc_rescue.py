"""MPC's rescue (``MPCSettings.rescue_budget``): a replanning whose best rest is predicted to
miss the goal or fail searches on with more candidates (docs/robustness.md, "Closed loop:
mpc").

The truths are hand-made costs with one region of good rests: how many candidates the
search asks for, and whether it finds the region, follow from the budget and the rescue.
"""

from __future__ import annotations

import numpy as np

from optimizers.solvers.mpc.rest_search import search_rest
from optimizers.solvers.mpc.settings import MPCSettings

SETTINGS = MPCSettings(batch_size=8)
TROUBLE = 1e9  # the least a miss is charged (a scenario's N C)
WARM = np.array([0, 0, 0, 0, 0, 0, 0, 0])


def counted(costs_of):
    """``costs_of`` and the number of candidates it was asked to cost."""
    asked = [0]

    def wrapped(batch):
        asked[0] += len(batch)
        return costs_of(batch)

    return wrapped, asked


def far_goal(batch):
    """Good (below TROUBLE) only where the rest ends in 2, 2, 2; worse the farther."""
    far = np.sum(np.asarray(batch)[:, -3:] != 2, axis=1)
    return np.where(far == 0, 1.0 + np.sum(batch, axis=1), TROUBLE + far)


def test_a_search_in_trouble_goes_on_until_it_is_out_of_it():
    """Within 12 candidates no rest ends in 2, 2, 2; with 400 more the search finds one and
    stops soon after (it goes on only while the best is in trouble)."""
    costs, asked = counted(far_goal)
    rest, cost, _ = search_rest(costs, WARM, 12, 3, SETTINGS, np.random.default_rng(0))
    assert cost >= TROUBLE and asked[0] <= 12
    costs, asked = counted(far_goal)
    rest, cost, _ = search_rest(costs, WARM, 12, 3, SETTINGS, np.random.default_rng(0),
                                rescue=(400, TROUBLE))  # fmt: skip
    assert cost < TROUBLE and rest[-3:].tolist() == [2, 2, 2]
    assert 12 < asked[0] < 12 + 400


def test_a_search_out_of_trouble_spends_its_budget_alone():
    """The warm start already good: the rescue is never drawn on, and the search is the one
    without it, draw for draw."""
    good = np.array([0, 0, 0, 0, 0, 2, 2, 2])
    runs = []
    for rescue in [(0, float("inf")), (400, TROUBLE)]:
        costs, asked = counted(far_goal)
        rest, cost, warm = search_rest(costs, good, 24, 3, SETTINGS, np.random.default_rng(1),
                                       rescue=rescue)  # fmt: skip
        runs.append((rest.tolist(), cost, warm, asked[0]))
    assert runs[0] == runs[1] and runs[0][3] <= 24 and runs[0][1] < TROUBLE
