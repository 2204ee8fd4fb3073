"""simulate_torques: motor torques replayed on the physical plant, judged as every rollout.

The truths are independent of the engine: MuJoCo's integration of the same arm under the
same torques (``tests/helpers_mujoco.py``), eq. (21) and the link-circle distances computed
here with numpy from MuJoCo's states, and the arm at rest under zero torque.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers_mujoco import run_mujoco

import ua_env
from ua_env import simulate, simulate_torques
from ua_env.rollouts.torques import applied_torques

#: The robust PSC plan of docs/robustness.md, collision-free on the physical plant.
ROBUST_PLAN = [int(c) for c in "22221202211112112112"]


def physical(name="paper", torque=()):
    scenario = ua_env.load_scenario(name)
    limits = dataclasses.replace(scenario.limits, torque=torque)
    return dataclasses.replace(scenario, plant="physical", limits=limits)


def circle_clearance(scenario, states):
    """The least distance of the arm's link segments to the scenario's circles, per state,
    by plain geometry (the arm's forward kinematics with numpy)."""
    n = scenario.n_joints
    theta = np.cumsum(states[:, :n], axis=1)
    lengths = np.asarray(scenario.arm.lengths)[:, None]
    steps = np.stack([np.cos(theta), np.sin(theta)], axis=-1) * lengths
    joints = np.concatenate([np.zeros((len(states), 1, 2)), np.cumsum(steps, axis=1)], axis=1)
    a, b = joints[:, :-1], joints[:, 1:]
    best = np.full(len(states), np.inf)
    for circle in scenario.obstacles:
        c = np.asarray(circle.center)
        t = np.clip(np.sum((c - a) * (b - a), -1) / np.sum((b - a) ** 2, -1), 0.0, 1.0)
        nearest = a + t[..., None] * (b - a)
        d = np.linalg.norm(c - nearest, axis=-1) - circle.radius
        best = np.minimum(best, d.min(axis=1))
    return best


def energy(scenario, states):
    """Eq. (21) of the states after each step (row 0, the start, not counted)."""
    error = states[1:] - np.asarray(scenario.goal)
    return float(np.sum(error**2 * np.asarray(scenario.weights)))


def judge(scenario, states):
    """(outcome label, steps run) of the motion ``states`` by the rules of docs/physics.md:
    a step past the divergence limits is rejected and ends the run "diverged"; a step
    after which a link touches a circle ends it "collision" (that step counted)."""
    n, limits = scenario.n_joints, scenario.limits
    goal = np.asarray(scenario.goal)
    runaway = (np.abs(states[:, :n] - goal[:n]).max(axis=1) > limits.max_angle_error) | (
        np.abs(states[:, n:] - goal[n:]).max(axis=1) > limits.max_speed
    )
    contact = circle_clearance(scenario, states) <= 0.0
    for k in range(1, len(states)):
        if runaway[k]:
            return "diverged", k - 1
        if contact[k]:
            return "collision", k
    return "completed", len(states) - 1


def piecewise(seed, amplitude, hold=20):
    """Random torques, uniform within +-amplitude, a new level every ``hold`` steps."""
    levels = np.random.default_rng(seed).uniform(-amplitude, amplitude, (1000 // hold, 2))
    return np.repeat(levels, hold, axis=0)


@pytest.mark.parametrize(
    ("torques", "outcome"),
    [
        (piecewise(1, 0.02), "completed"),
        (np.tile([0.02, 0.0], (1000, 1)), "collision"),  # swung into the obstacle
        (piecewise(0, 0.05), "diverged"),  # spun past the angle limit
    ],
)
def test_a_replay_matches_mujoco_step_for_step(torques, outcome):
    pytest.importorskip("mujoco")
    scenario = physical(torque=(0.6, 0.2))
    result = simulate_torques(scenario, torques)
    reference = run_mujoco(scenario, np.zeros(6), torques)
    label, ran = judge(scenario, reference)
    assert (result.outcome.label, result.steps) == (label, ran)
    assert label == outcome  # the case covers what it says
    np.testing.assert_allclose(result.states, reference[: ran + 1], rtol=0, atol=1e-8)
    assert result.energy == pytest.approx(energy(scenario, reference[: ran + 1]), rel=1e-9)
    clearance = circle_clearance(scenario, reference[: ran + 1])
    np.testing.assert_allclose(result.clearances, clearance, rtol=0, atol=1e-9)
    assert result.min_clearance == pytest.approx(clearance.min(), abs=1e-9)


def test_zero_torque_leaves_the_arm_at_rest():
    scenario = physical()
    result = simulate_torques(scenario, np.zeros((scenario.n_steps, 2)))
    assert result.completed and not result.reached_goal
    assert np.all(result.states == 0.0)
    # Every step costs e^T W e of the start state's error to the goal.
    assert result.energy == pytest.approx(scenario.n_steps * 3 * 1e4, rel=1e-12)
    assert result.max_angle_error == 1.0
    assert result.sequence.size == 0 and np.all(result.controllers == -1)


def test_the_torques_a_psc_plan_applied_replay_its_motion():
    # The closed loop computes new torques at every RK4 stage; a replay holds one torque
    # over each step (the stages' RK4-weighted mean), so it follows the plan to O(h^2),
    # not to the bit.
    scenario = physical()
    plan = simulate(scenario, [2] * 20)
    replay = simulate_torques(scenario, applied_torques(plan))
    assert replay.completed and replay.reached_goal == plan.reached_goal
    assert np.max(np.abs(replay.states - plan.states)) < 5e-3
    assert replay.energy == pytest.approx(plan.energy, rel=1e-3)
    assert replay.min_clearance == pytest.approx(plan.min_clearance, abs=2e-4)


def test_an_open_loop_replay_drifts_where_the_plan_is_sensitive():
    # The robust plan's later intervals amplify any torque error (no feedback acts on the
    # replay): its first 3 s replay to 2 mrad, the end drifts by tenths of a radian.
    scenario = physical()
    plan = simulate(scenario, ROBUST_PLAN)
    replay = simulate_torques(scenario, applied_torques(plan))
    early = np.abs(replay.states[:301, :3] - plan.states[:301, :3]).max()
    assert early < 2e-3
    assert np.abs(replay.states[-1, :3] - plan.states[-1, :3]).max() > 50 * early
    # The stages' first torque alone, held over the step, is an error of O(h): it drifts
    # from the start.
    first_stage = simulate_torques(scenario, plan.torques)
    assert np.abs(first_stage.states[:301, :3] - plan.states[:301, :3]).max() > 20 * early


def test_limits_are_refused_not_clipped():
    scenario = physical(torque=(1.0, 0.5))
    torques = np.zeros((scenario.n_steps, 2))
    torques[3, 1] = 0.5  # at the limit: allowed
    simulate_torques(scenario, torques)
    torques[7, 1] = -0.51
    with pytest.raises(ValueError, match=r"torques\[7, 1\] = -0.51 N m exceeds motor 1's limit"):
        simulate_torques(scenario, torques)


@pytest.mark.parametrize(
    ("torques", "message"),
    [
        (np.zeros((999, 2)), r"torques must have shape \(N, m\) = \(1000, 2\)"),
        (np.zeros((1000, 3)), r"got shape \(1000, 3\)"),
        (np.zeros(1000), r"got shape \(1000,\)"),
        (np.full((1000, 2), np.nan), r"torques\[0, 0\] is not finite"),
    ],
)
def test_bad_torques_are_one_line_errors(torques, message):
    with pytest.raises(ValueError, match=message) as caught:
        simulate_torques(physical(), torques)
    assert "\n" not in str(caught.value)
