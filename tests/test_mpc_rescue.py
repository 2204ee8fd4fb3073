"""MPC's rescue (``MPCSettings.rescue_budget``): a replanning whose best rest is predicted to
miss the goal or fail searches on with more candidates; with ``lost_rescue`` also where the
guard did not fire, from other starts (docs/robustness.md, "Closed loop: mpc").

The truths are hand-made costs with one region of good rests: how many candidates the
search asks for, and whether it finds the region, follow from the budget and the rescue;
and on the paper scenario, a push that leaves the plan in hand off the goal.
"""

from __future__ import annotations

import numpy as np
import pytest

from optimizers.solvers.mpc.rest_search import search_elsewhere, search_rest
from optimizers.solvers.mpc.settings import MPCSettings
from optimizers.solvers.mpc.solver import MPCPolicy
from ua_env import load_scenario
from ua_env.rollouts.batch import advance_states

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


def test_a_lost_search_starts_again_from_the_cheapest_start():
    """From a miss whose neighbours within 12 candidates all miss, the search from the
    starts (a given rest and the held PSCs) finds the good region through the start that
    lies in it (a held 2), spends no more than its budget, and keeps the miss found where
    nothing beats it."""
    costs, asked = counted(far_goal)
    found = search_rest(costs, WARM, 12, 3, SETTINGS, np.random.default_rng(0))[:2]
    assert found[1] >= TROUBLE
    other = np.array([1] * 8)
    costs, asked = counted(far_goal)
    rest, cost = search_elsewhere(costs, other, found, 40, 3, SETTINGS,
                                  np.random.default_rng(0))  # fmt: skip
    assert cost < TROUBLE and rest[-3:].tolist() == [2, 2, 2] and asked[0] <= 40
    assert cost == far_goal(rest[None, :])[0]
    hopeless = search_elsewhere(lambda batch: np.full(len(batch), 2 * TROUBLE), other, found,
                                40, 3, SETTINGS, np.random.default_rng(0))  # fmt: skip
    assert hopeless[0].tolist() == found[0].tolist() and hopeless[1] == found[1]


PAPER = load_scenario("paper")


def replanned(lost_rescue: bool, push: float):
    """The paper scenario on its nominal model: the first 6 intervals played as planned,
    then the joint rates pushed by +-``push`` rad/s; the predicted cost of the plan in hand
    before and after the replanning at interval 6, the trouble level (N C), the candidates
    that replanning costed, the plan and whether the lost rescue searched."""
    policy = MPCPolicy(first_budget=300, replan_budget=16, rescue_budget=200,
                       lost_rescue=lost_rescue, seed=0)  # fmt: skip
    policy.reset(PAPER)
    state = np.asarray(PAPER.start, dtype=np.float64)
    for interval in range(6):
        state = advance_states(PAPER, state[None], interval, policy(state, interval)).state[0]
    state[PAPER.n_joints :] += push * np.array([1.0, -1.0, 1.0])
    before = policy.predicted_costs(state, 6, policy.plan[None, 6:])[0]
    evaluations = policy.evaluations
    policy(state, 6)
    spent = policy.evaluations - evaluations
    after = policy.predicted_costs(state, 6, policy.plan[None, 6:])[0]
    return before, after, policy._trouble, spent, policy.plan.tolist(), policy.lost[-1]


def test_a_push_that_loses_the_goal_is_rescued_from_other_starts():
    """A push of 0.6 rad/s leaves the plan in hand and its 16 neighbours off the goal; the
    rescue from the first plan's rest and the held PSCs finds a rest predicted to reach it,
    with the 200 more candidates. Without the push nothing is lost, and the replanning is
    the one without the option, candidate for candidate."""
    before, after, trouble, spent, _, lost = replanned(False, 0.6)
    assert before >= trouble and after >= trouble and spent == 16 and not lost
    before, after, trouble, spent, _, lost = replanned(True, 0.6)
    assert before >= trouble > after and spent == 16 + 200 and lost
    assert replanned(True, 0.0) == replanned(False, 0.0)


def test_lost_rescue_needs_candidates():
    with pytest.raises(ValueError, match="lost_rescue searches again with the rescue's "
                                         "candidates: it needs rescue_budget >= 1"):
        MPCSettings(lost_rescue=True)
    with pytest.raises(ValueError, match="lost_rescue must be True or False, got 1"):
        MPCSettings(lost_rescue=1, rescue_budget=10)
