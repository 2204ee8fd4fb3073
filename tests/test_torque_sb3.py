"""The torque env's Stable-Baselines3 VecEnv: step for step what SB3's ``DummyVecEnv`` of
scalar torque envs gives, through SB3's own wrappers and checks."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecCheckNan, VecMonitor, VecNormalize

import ua_env  # noqa: F401  (registers the ids)
from ua_env.envs.registration import TORQUE_ENV_ID
from ua_env.envs.torque_sb3_vec_env import UnderactuatedAvoidTorqueVecEnv

#: 20 actions an episode instead of 200: episodes end within a test's few dozen steps.
CONTROL_STEPS = 50


def test_sb3_check_env_on_the_single_torque_env():
    with warnings.catch_warnings():
        # SB3 advises a [-1, 1] action box; this env's box is the motors' limits in N m.
        warnings.simplefilter("ignore", UserWarning)
        sb3_check_env(gym.make(TORQUE_ENV_ID, control_steps=CONTROL_STEPS).unwrapped, warn=True)


#: What every step's info holds (the vector env's keys, whatever else the scalar env adds).
STEP_KEYS = {"energy", "total_energy", "min_clearance", "episode_min_clearance", "torque",
             "outcome", "time", "steps"}  # fmt: skip


def terminated(info) -> bool:
    return "terminal_observation" in info and not info["TimeLimit.truncated"]


def random_torques(rng, space, n_envs):
    """Torques up to 1.5 x the limits (the motors saturate them), except env 0's, zero:
    its arm rests and its episodes complete (random torques collide or diverge)."""
    high = space.high.astype(np.float64)
    actions = rng.uniform(-1.5, 1.5, size=(n_envs, high.size)) * high
    actions[0] = 0.0
    return actions.astype(np.float32)


def run_against_dummy_vec_env(n_envs, n_steps, seed, **kwargs):
    venv = UnderactuatedAvoidTorqueVecEnv(n_envs, control_steps=CONTROL_STEPS, **kwargs)
    dummy = DummyVecEnv(
        [lambda: gym.make(TORQUE_ENV_ID, control_steps=CONTROL_STEPS, **kwargs)] * n_envs
    )
    assert venv.observation_space == dummy.observation_space
    assert venv.action_space == dummy.action_space
    venv.seed(seed)
    dummy.seed(seed)
    obs, expected = venv.reset(), dummy.reset()
    assert obs.dtype == np.float32 and np.array_equal(obs, expected)
    rng = np.random.default_rng(seed)
    stats = {"dones": 0, "truncated": 0, "outcomes": set(), "successes": 0}
    for t in range(n_steps):
        actions = random_torques(rng, venv.action_space, n_envs)
        obs, rewards, dones, infos = venv.step(actions)
        d_obs, d_rewards, d_dones, d_infos = dummy.step(actions)
        assert np.array_equal(obs, d_obs), t
        assert rewards.dtype == d_rewards.dtype == np.float32
        assert np.array_equal(rewards, d_rewards), t
        assert np.array_equal(dones, d_dones), t
        for e, (info, d_info) in enumerate(zip(infos, d_infos, strict=True)):
            assert ("terminal_observation" in info) == bool(dones[e])
            if dones[e]:
                assert np.array_equal(info["terminal_observation"], d_info["terminal_observation"])
                assert info["TimeLimit.truncated"] is d_info["TimeLimit.truncated"]
                stats["dones"] += 1
                stats["truncated"] += info["TimeLimit.truncated"]
                stats["outcomes"].add(info["outcome"])
                stats["successes"] += bool(info.get("is_success", False))
            for key in set(info) & set(d_info) - {"terminal_observation"}:
                assert np.array_equal(info[key], d_info[key]), (t, e, key)
                assert type(info[key]) is type(d_info[key]), (t, e, key)
            ended = {"score", "final_error", "is_success"} if terminated(info) else set()
            assert STEP_KEYS | ended <= set(info) & set(d_info), (t, e)
    return stats


def test_it_matches_dummy_vec_env_of_scalar_torque_envs():
    stats = run_against_dummy_vec_env(4, 70, seed=0)
    assert stats["dones"] >= 8
    assert "completed" in stats["outcomes"] and len(stats["outcomes"]) >= 2
    assert stats["truncated"] == 0  # the episodes end at the horizon by themselves


def test_it_matches_dummy_vec_env_with_a_time_limit_and_a_reward_scale():
    stats = run_against_dummy_vec_env(3, 30, seed=1, max_episode_steps=7, reward_scale=1e-7)
    assert stats["truncated"] > 0


def test_sb3_wrappers_and_nan_check_accept_it():
    n_envs = 3
    venv = VecNormalize(VecMonitor(VecCheckNan(
        UnderactuatedAvoidTorqueVecEnv(n_envs, control_steps=CONTROL_STEPS, reward_scale=1e-7),
        raise_exception=True,
    )), norm_reward=False)  # fmt: skip
    venv.seed(0)
    venv.reset()
    rng = np.random.default_rng(2)
    episodes = []
    for _ in range(45):
        _, _, dones, infos = venv.step(random_torques(rng, venv.action_space, n_envs))
        episodes += [info["episode"] for info, done in zip(infos, dones, strict=True) if done]
    assert len(episodes) >= n_envs * 2
    assert all(ep["l"] <= 20 for ep in episodes)


def test_methods_attributes_and_bad_actions():
    venv = UnderactuatedAvoidTorqueVecEnv(2, control_steps=CONTROL_STEPS)
    assert venv.get_attr("control_steps") == [CONTROL_STEPS] * 2
    assert venv.get_attr("render_mode", indices=[1]) == [None]
    assert venv.env_is_wrapped(Monitor) == [False, False]
    assert venv.get_images() == [None, None]
    with pytest.raises(AttributeError, match="no_such_attribute"):
        venv.get_attr("no_such_attribute")
    with pytest.raises(AttributeError, match="reset_row"):
        venv.env_method("reset_row")
    with pytest.raises(AttributeError, match="share one engine"):
        venv.set_attr("control_steps", 5)
    venv.reset()
    with pytest.raises(RuntimeError, match="step_async"):
        venv.step_wait()
    with pytest.raises(ValueError, match=r"expected shape \(2, 2\)"):
        venv.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.array([[0.0, np.nan], [0.0, 0.0]]))
    with pytest.raises(ValueError, match="control_steps must divide"):
        UnderactuatedAvoidTorqueVecEnv(2, control_steps=7)
