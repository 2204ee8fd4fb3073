"""MPC tells the arm's controller delay from the motion (``MPCSettings.identify_delay``,
docs/robustness.md "Closed loop: mpc").

The truth is the plant's own: the digital controller the stepper runs (sample-and-hold, its
delay), which the closed loop is not told, and the nominal closed loop, whose decisions a
controller on an arm without delay must repeat.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from optimizers.solvers.mpc.solver import MPCPolicy
from ua_env import load_scenario
from ua_env.physics.model import compile_model
from ua_env.physics.outcome import Outcome
from ua_env.rollouts.stepper import IntervalStepper
from ua_env.scenarios.plant import Disturbances

PHYSICAL = dataclasses.replace(load_scenario("paper"), plant="physical")
SMALL = dict(first_budget=60, replan_budget=10, batch_size=8, identify=4, verify=2,
             track_state=True, verify_cost=True, guard=True)  # fmt: skip


def closed_loop(policy: MPCPolicy, disturbances: Disturbances, intervals: int):
    """``policy`` on the nominal arm run by ``disturbances``' controller, noise-free, for
    ``intervals`` intervals: the applied PSCs and the candidate in use at each."""
    stepper = IntervalStepper(compile_model(PHYSICAL, disturbances=disturbances))
    stepper.reset()
    policy.reset(PHYSICAL)
    applied, used = [], []
    for j in range(intervals):
        applied.append(policy(stepper.state.copy(), j))
        used.append(None if policy.delays is None else policy.delays.in_use)
        assert stepper.step(j, applied[-1])[0] == Outcome.COMPLETED
    return np.array(applied), used


@pytest.mark.parametrize("delay_steps", [1, 2, 4])
def test_the_delay_of_the_arms_controller_is_told_from_its_motion(delay_steps):
    """On an arm whose controller samples and holds and sees the state 1, 2 or 4 steps
    late, the candidate in use from the second interval's replanning on is that controller,
    and the replanner's model and the filter's members run it."""
    policy = MPCPolicy(**SMALL, identify_delay=0.04, seed=3)
    late = Disturbances(sample_hold=True, delay=delay_steps * PHYSICAL.time_step)
    _, used = closed_loop(policy, late, 4)
    assert used[0] == (False, 0)  # nothing measured yet: the scenario's own controller
    assert used[1:] == [(True, delay_steps)] * 3
    members = policy.ensemble.members()
    assert members.sample_hold.all() and (members.delay_steps == delay_steps).all()
    assert policy.identified.delay_steps[0] == delay_steps


def test_without_a_delay_the_closed_loop_is_the_one_not_told_to_look():
    """On the continuous controller the scenario states, that controller explains every
    interval exactly: it stays in use and every decision is the one without the option."""
    plain, _ = closed_loop(MPCPolicy(**SMALL, seed=3), Disturbances(), 8)
    told, used = closed_loop(MPCPolicy(**SMALL, identify_delay=0.03, seed=3), Disturbances(), 8)
    np.testing.assert_array_equal(told, plain)
    assert used == [(False, 0)] * 8


def test_a_delay_off_the_time_grid_or_without_identification_is_refused():
    with pytest.raises(ValueError, match="identify_delay .* whole number of time steps"):
        MPCPolicy(**SMALL, identify_delay=0.025).reset(PHYSICAL)
    with pytest.raises(ValueError, match="identify_delay .* needs identify >= 2"):
        MPCPolicy(identify_delay=0.01)
    with pytest.raises(ValueError, match=r"identify_delay must be a number in \[0, inf\), got nan"):
        MPCPolicy(**SMALL, identify_delay=float("nan"))
