"""MPC's guard (``MPCSettings.guard``): the plan in hand checked on the filter's members at
every interval, and replanned on them when it fails on one (docs/robustness.md, "Measured:
mpc against the open-loop plans").

The truths are the plant's own: the nominal closed loop, whose decisions a guard whose
members are all the nominal arm must repeat, and the members' own rollouts of the rests
the guarded controller kept and chose.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from optimizers.solvers.mpc.prediction import predict_rests
from optimizers.solvers.mpc.solver import MPCPolicy
from ua_env import Uncertainty, advance_states, load_scenario, simulate
from ua_env.physics.model import compile_model
from ua_env.physics.model_batch import take_rows
from ua_env.physics.outcome import Outcome
from ua_env.physics.plant import measured_state
from ua_env.rollouts.stepper import IntervalStepper

PHYSICAL = dataclasses.replace(load_scenario("paper"), plant="physical")
SMALL = dict(first_budget=60, replan_budget=10, batch_size=8)
#: +-8 % on every parameter and the benchmark's sensor noise (1 mrad, 10 mrad/s).
WIDE = dataclasses.replace(PHYSICAL, uncertainty=Uncertainty(
    masses=0.08, lengths=0.08, com=0.08, inertias=0.08, q_noise=1e-3, qd_noise=1e-2))  # fmt: skip
GUARDED = dict(SMALL, identify=8, verify=4, verify_margin=0.002, track_state=True,
               verify_cost=True, guard=True, hysteresis=0.02, margin=0.005)  # fmt: skip


def test_a_guard_whose_members_are_the_nominal_arm_repeats_the_nominal_closed_loop():
    """Without model error or noise every member is the nominal arm, on which the plan in
    hand always completes: the guard never fires, and the decisions (and the guarantee of
    tests/test_mpc.py, never worse than the first plan) are the nominal's."""
    reference = MPCPolicy(**SMALL, seed=2)
    policy = MPCPolicy(**dict(GUARDED, margin=0.0, verify_margin=0.0, hysteresis=0.0),
                       seed=2)  # fmt: skip
    applied = {}
    for label, controller in (("nominal", reference), ("guarded", policy)):
        controller.reset(PHYSICAL)
        state, psc = np.asarray(PHYSICAL.start, dtype=np.float64), []
        for j in range(PHYSICAL.n_intervals):
            psc.append(controller(state, j))
            state = advance_states(PHYSICAL, state[None, :], j, psc[-1]).state[0]
        applied[label] = np.array(psc)
    np.testing.assert_array_equal(applied["guarded"], applied["nominal"])
    assert not any(policy.guarded) and len(policy.guarded) == PHYSICAL.n_intervals
    first, closed = simulate(PHYSICAL, policy.first_plan), simulate(PHYSICAL, applied["guarded"])
    assert closed.outcome == Outcome.COMPLETED and closed.energy <= first.energy


def on_members(policy, interval: int, rests):
    """Each rest rolled on the policy's verify members, each from its own state (what the
    guard checks and replans with), by the prediction itself: (the Prediction, rows
    rest-major, and the mean cost of each rest over the members)."""
    rows = np.arange(policy.settings.verify)
    members = take_rows(policy.ensemble.members(), np.tile(rows, len(rests)))
    starts = np.tile(policy.ensemble.states[rows], (len(rests), 1))
    pred = predict_rests(WIDE, policy._last[0], interval, np.repeat(rests, len(rows), axis=0),
                         models=members, memory=policy._memory, starts=starts)  # fmt: skip
    return pred, policy._costs(pred).reshape(len(rests), len(rows)).mean(axis=1)


@pytest.mark.parametrize(("verify_margin", "goal"), [(0.002, False), (1.0, False),
                                                     (0.002, True)])  # fmt: skip
def test_the_guard_fires_exactly_when_the_plan_in_hand_fails_on_a_member(verify_margin, goal):
    """The nominal arm told +-8 % and measured with the benchmark's noise: the guard fires
    at an interval exactly when the plan in hand, rolled on the verify members from their
    states, fails on one or passes one closer than ``verify_margin`` (1 m: always, from
    the first identified interval on), or with ``guard_goal`` ends one outside the goal
    tolerance; and a rest it switches to costs less than the plan in hand, by the
    hysteresis, in the mean over those members."""
    model = compile_model(WIDE, disturbances=dataclasses.replace(
        WIDE.disturbances, q_noise=1e-3, qd_noise=1e-2, seed=11))  # fmt: skip
    stepper = IntervalStepper(model)
    stepper.reset()
    policy = MPCPolicy(**dict(GUARDED, verify_margin=verify_margin, guard_goal=goal), seed=1)
    policy.reset(WIDE)
    switched = 0
    for j in range(6):
        measured = measured_state(stepper.state.copy(), j * model.steps_per_interval,
                                  model.q_noise, model.qd_noise, model.noise_seed)  # fmt: skip
        kept = policy.plan[j:].copy()
        psc = policy(measured, j)
        fired = policy.guarded[-1]
        if j == 0:
            assert not fired  # nothing identified yet
        else:  # the members and the state planned from are this interval's until the next
            pred, _ = on_members(policy, j, kept[None, :])
            fails = (pred.outcome != 0) | (pred.min_clearance < verify_margin)
            if goal:
                fails |= pred.final_error > WIDE.goal_tolerance
            assert fired == bool(fails.any())
        if fired and not np.array_equal(policy.plan[j:], kept):
            switched += 1
            costs = on_members(policy, j, np.array([policy.plan[j:], kept]))[1]
            assert costs[0] < (1 - policy.settings.hysteresis) * costs[1]
        assert stepper.step(j, psc)[0] == Outcome.COMPLETED
    if verify_margin == 1.0:
        assert all(policy.guarded[1:]) and switched > 0
    if goal:
        assert any(policy.guarded)  # on this arm some member misses the goal


def test_guard_without_verify_members_is_refused():
    with pytest.raises(ValueError, match="guard"):
        MPCPolicy(identify=4, guard=True)
    with pytest.raises(ValueError, match="guard"):
        MPCPolicy(identify=4, verify=2, guard="yes")
    with pytest.raises(ValueError, match="guard_goal"):
        MPCPolicy(identify=4, verify=2, guard_goal=True)
