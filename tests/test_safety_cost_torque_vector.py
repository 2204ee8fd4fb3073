"""The torque vector env's safety costs (docs/env.md, "Safety costs"): each sub-env's
``infos["cost"]`` is the scalar torque env's for the same torques, step for step, and its
episode cost the sum (tests/test_safety_cost.py checks the scalar env's against pymunk)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import ua_env
from ua_env.envs.registration import TORQUE_ENV_ID
from ua_env.envs.torque_env import UnderactuatedAvoidTorqueEnv
from ua_env.wrappers import SafetyVectorStep

#: The robust PSC plan of docs/robustness.md (its torques enter d_r on the physical plant).
ROBUST_PLAN = [int(c) for c in "22221202211112112112"]


def test_torque_vector_env_infos_carry_the_scalar_envs_costs():
    scalar = UnderactuatedAvoidTorqueEnv(control_steps=1)
    torques = ua_env.simulate(scalar.scenario, ROBUST_PLAN).torques
    scalar.reset()
    expected = []
    for action in torques:
        *_, terminated, _, info = scalar.step(action)
        expected.append(info["cost"])
        if terminated:
            break
    assert sum(expected) > 0 and info["episode_cost"] == sum(expected)

    env = SafetyVectorStep(gym.make_vec(TORQUE_ENV_ID, num_envs=2, control_steps=1))
    _, infos = env.reset()
    np.testing.assert_array_equal(infos["cost"], [0.0, 0.0])
    got = []
    for action in torques[: len(expected)]:  # sub-env 1 holds the arm still: never in d_r
        _, _, costs, terminated, _, infos = env.step(np.stack([action, np.zeros(2)]))
        np.testing.assert_array_equal(costs, infos["cost"])
        got.append(costs)
    got = np.array(got)
    assert got[:, 0].tolist() == expected and not got[:, 1].any()
    assert terminated.tolist() == [True, False]
    assert infos["_episode_cost"].tolist() == [True, False]
    assert infos["episode_cost"][0] == sum(expected)
    _, _, costs, _, _, infos = env.step(np.zeros((2, 2)))  # sub-env 0 resets: no period ran
    np.testing.assert_array_equal(costs, [0.0, 0.0])
    assert 0.0 <= infos["cost_continuous"].min() <= infos["cost_continuous"].max() <= 1.0
