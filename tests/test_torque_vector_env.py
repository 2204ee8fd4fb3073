"""The torque env's native vector env against E scalar torque envs, step for step.

Gymnasium's NEXT_STEP autoreset is played out on the scalar envs by hand (the step after
an episode ends resets it: the reset's observation, reward 0, both flags False).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from ua_env.envs.registration import TORQUE_ENV_ID
from ua_env.envs.torque_env import UnderactuatedAvoidTorqueEnv
from ua_env.envs.torque_vector_env import UnderactuatedAvoidTorqueVectorEnv
from ua_env.scenarios.torque_task import TORQUE_LIMITS


def actions_for(steps, num_envs, seed=5):
    """Per sub-env: sub-env 0 at rest, 1 swinging into the obstacle (an early end and an
    autoreset), the others random torques, some past the limits (saturated)."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.3, 1.3, (steps, num_envs, 2)) * np.array([0.02, 0.02])
    actions[:, 0] = 0.0
    actions[:, 1] = [0.1, 0.0]
    actions[::7, 2:] = [5.0, -5.0]
    return actions


def test_make_vec_gives_the_native_vector_env():
    envs = gym.make_vec(TORQUE_ENV_ID, num_envs=3)
    assert isinstance(envs.unwrapped, UnderactuatedAvoidTorqueVectorEnv)
    assert envs.single_action_space.shape == (2,)
    np.testing.assert_array_equal(envs.single_action_space.high, np.float32(TORQUE_LIMITS))
    assert envs.action_space.shape == (3, 2)


@pytest.mark.parametrize("control_steps", [5, 20])
def test_the_vector_env_steps_as_its_scalar_envs(control_steps):
    num_envs, steps = 4, 1000 // control_steps + 30  # past one whole episode
    vector = UnderactuatedAvoidTorqueVectorEnv(num_envs, control_steps=control_steps,
                                               reward_scale=1e-6)  # fmt: skip
    scalars = [UnderactuatedAvoidTorqueEnv(control_steps=control_steps, reward_scale=1e-6)
               for _ in range(num_envs)]  # fmt: skip
    obs, infos = vector.reset(seed=0)
    for i, env in enumerate(scalars):
        single_obs, info = env.reset(seed=i)
        np.testing.assert_array_equal(obs[i], single_obs)
        assert infos["min_clearance"][i] == info["min_clearance"]
    ended = np.zeros(num_envs, dtype=bool)
    seen_end = np.zeros(num_envs, dtype=bool)
    for t, actions in enumerate(actions_for(steps, num_envs)):
        obs, reward, terminated, truncated, infos = vector.step(actions)
        for i, env in enumerate(scalars):
            if ended[i]:
                single_obs, info = env.reset()
                single = (single_obs, 0.0, False, False, info)
            else:
                single = env.step(actions[i])
            np.testing.assert_array_equal(obs[i], single[0], err_msg=f"step {t}, env {i}")
            assert reward[i] == single[1] and terminated[i] == single[2]
            assert not truncated[i] and not single[3]
            info = single[4]
            for key in ("energy", "total_energy", "min_clearance", "episode_min_clearance",
                        "outcome", "time", "steps"):  # fmt: skip
                assert infos[key][i] == info[key], (t, i, key)
            np.testing.assert_array_equal(infos["torque"][i], info["torque"])
            if terminated[i]:
                for key in ("score", "final_error", "is_success"):
                    assert infos[key][i] == info[key] and infos[f"_{key}"][i], (t, i, key)
        ended = terminated | truncated
        seen_end |= ended
    assert seen_end.all()  # every sub-env finished an episode (sub-env 1 early)


def test_truncation_by_max_episode_steps():
    envs = UnderactuatedAvoidTorqueVectorEnv(2, max_episode_steps=3)
    envs.reset(seed=0)
    for _ in range(2):
        _, _, terminated, truncated, _ = envs.step(np.zeros((2, 2)))
        assert not truncated.any()
    _, _, terminated, truncated, _ = envs.step(np.zeros((2, 2)))
    assert truncated.all() and not terminated.any()
    _, reward, _, truncated, infos = envs.step(np.zeros((2, 2)))  # the autoreset step
    assert not truncated.any() and np.all(reward == 0.0) and np.all(infos["steps"] == 0)


@pytest.mark.parametrize(
    ("keywords", "message"),
    [
        ({"scenario": "paper"}, "needs motor limits"),
        ({"control_steps": 7}, "control_steps must divide"),
        ({"num_envs": 0}, "num_envs must be an integer >= 1"),
    ],
)
def test_bad_arguments_are_one_line_errors(keywords, message):
    with pytest.raises(ValueError, match=message) as caught:
        UnderactuatedAvoidTorqueVectorEnv(**{"num_envs": 2, **keywords})
    assert "\n" not in str(caught.value)


def test_bad_actions_are_one_line_errors():
    envs = UnderactuatedAvoidTorqueVectorEnv(2)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"expected shape \(2, 2\), got \(2,\)"):
        envs.step(np.zeros(2))
