"""The forward kinematics of :mod:`ua_env.scenarios.kinematics` (plain Python) against the
compiled kernels the physics core runs: the same joint positions to the last bit."""

from __future__ import annotations

import numpy as np
import pytest

import ua_env
from ua_env.physics.dynamics import ArmDynamics
from ua_env.scenarios.kinematics import joint_positions


@pytest.mark.parametrize("name", ua_env.builtin_scenarios())
def test_joint_positions_equal_the_compiled_kernels_bit_for_bit(name):
    arm = ua_env.load_scenario(name).arm
    compiled = ArmDynamics(arm)
    rng = np.random.default_rng(0)
    for q in rng.uniform(-2 * np.pi, 2 * np.pi, size=(200, arm.n_joints)):
        np.testing.assert_array_equal(joint_positions(arm.lengths, q), compiled.joint_positions(q))


def test_joint_positions_refuse_a_wrong_shape():
    with pytest.raises(ValueError, match=r"q must have shape \(3,\)"):
        joint_positions((1.0, 1.0, 1.0), [0.0, 0.0])
