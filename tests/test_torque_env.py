"""UnderactuatedAvoidTorque-v0: the motors commanded directly, one control period at a time.

Its episodes must be what ``simulate_torques`` makes of the same torques (itself checked
against MuJoCo in tests/test_simulate_torques.py), its return minus their score, and the
Gymnasium and Stable-Baselines3 checkers must accept it.
"""

from __future__ import annotations

import dataclasses
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import ua_env
from ua_env.envs.registration import TORQUE_ENV_ID
from ua_env.envs.torque_env import UnderactuatedAvoidTorqueEnv
from ua_env.scenarios.torque_task import TORQUE_LIMITS, torque_task_scenario


def play(env, period_torques):
    """Step ``env`` through ``period_torques`` (one row per action) until it ends: the
    return and the last info."""
    env.reset(seed=0)
    total = 0.0
    for action in period_torques:
        _, reward, terminated, truncated, info = env.step(action)
        total += reward
        assert not truncated
        if terminated:
            return total, info
    raise AssertionError("the episode did not end at the horizon")


def test_gymnasium_check_env():
    env = gym.make(TORQUE_ENV_ID)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the checker's float32 box notices
        gym_check_env(env.unwrapped, skip_render_check=True)


def test_sb3_check_env():
    checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        # SB3 advises a [-1, 1] action box; this env's box is the motors' limits in N m.
        warnings.simplefilter("ignore", UserWarning)
        checker.check_env(gym.make(TORQUE_ENV_ID).unwrapped, warn=True)


def test_the_id_is_the_task_on_the_physical_plant():
    env = gym.make(TORQUE_ENV_ID).unwrapped
    assert env.scenario == torque_task_scenario() and env.scenario.plant == "physical"
    assert env.action_space.shape == (2,)
    np.testing.assert_array_equal(env.action_space.high, np.float32(TORQUE_LIMITS))
    np.testing.assert_array_equal(env.action_space.low, -np.float32(TORQUE_LIMITS))
    assert env.control_steps == 5
    assert gym.spec(TORQUE_ENV_ID).max_episode_steps is None  # it ends its own episodes


@pytest.mark.parametrize(
    ("levels", "outcome"),
    [
        (np.zeros((200, 2)), "completed"),  # at rest: completed, the goal missed
        (np.tile([0.02, 0.0], (200, 1)), "collision"),  # swung into the obstacle
    ],
)
def test_an_episode_is_simulate_torques_of_its_actions(levels, outcome):
    env = UnderactuatedAvoidTorqueEnv()
    total, info = play(env, levels)
    replay = ua_env.simulate_torques(env.scenario, np.repeat(levels, 5, axis=0))
    assert info["outcome"] == replay.outcome.label == outcome
    assert info["steps"] == replay.steps
    # The same step costs, summed period by period: equal to rounding.
    assert info["total_energy"] == pytest.approx(replay.energy, rel=1e-12)
    assert total == pytest.approx(-replay.score, rel=1e-12)
    assert info["score"] == pytest.approx(replay.score, rel=1e-12)
    assert info["final_error"] == replay.max_angle_error
    assert info["is_success"] is replay.reached_goal is False
    assert info["episode_min_clearance"] == replay.min_clearance
    np.testing.assert_array_equal(env.unwrapped.trajectory, replay.states)


def test_control_period_and_reward_scale():
    scenario = torque_task_scenario()
    levels = np.random.default_rng(3).uniform(-0.01, 0.01, (50, 2))
    env = UnderactuatedAvoidTorqueEnv(scenario, control_steps=20, reward_scale=1e-6)
    total, info = play(env, levels)
    replay = ua_env.simulate_torques(scenario, np.repeat(levels, 20, axis=0))
    assert info["steps"] == replay.steps
    assert total == pytest.approx(-1e-6 * replay.score, rel=1e-12)


def test_a_torque_beyond_the_limit_saturates():
    env = UnderactuatedAvoidTorqueEnv()
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([5.0, -5.0], dtype=np.float32))
    np.testing.assert_array_equal(info["torque"], [TORQUE_LIMITS[0], -TORQUE_LIMITS[1]])
    at_limit = UnderactuatedAvoidTorqueEnv()
    at_limit.reset(seed=0)
    at_limit.step(np.array([TORQUE_LIMITS[0], -TORQUE_LIMITS[1]]))
    np.testing.assert_array_equal(env.state, at_limit.state)


@pytest.mark.parametrize(
    ("keywords", "message"),
    [
        ({"scenario": "paper"}, "needs motor limits: scenario 'paper' has no \\[limits\\] torque"),
        ({"control_steps": 3}, "control_steps must divide the scenario's 1000 integration steps"),
        ({"control_steps": 0}, "control_steps must be an integer >= 1"),
        ({"reward_scale": -1.0}, r"reward_scale must be a number in \(0, inf\)"),
    ],
)
def test_bad_arguments_are_one_line_errors(keywords, message):
    with pytest.raises(ValueError, match=message) as caught:
        gym.make(TORQUE_ENV_ID, **keywords)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("action", [np.zeros(3), np.array([np.nan, 0.0]), 0.1])
def test_bad_actions_are_one_line_errors(action):
    env = UnderactuatedAvoidTorqueEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="an action is 2 finite motor torques .* got") as caught:
        env.step(action)
    assert "\n" not in str(caught.value)


def test_it_plays_any_scenario_with_motor_limits():
    four = ua_env.load_scenario("four-link").with_plant("physical")
    limits = (1.0,) * len(four.arm.active)
    four = dataclasses.replace(four, limits=dataclasses.replace(four.limits, torque=limits))
    env = gym.make(TORQUE_ENV_ID, scenario=four)
    obs, _ = env.reset(seed=0)
    assert env.action_space.shape == (len(four.arm.active),)
    assert obs.shape == env.observation_space.shape
