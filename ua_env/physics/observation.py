"""The observation vector of the envs and of closed-loop policies: its size and bounds.

The values themselves are computed in compiled code by
:func:`ua_env.physics.integrator.observe_into` (beside :func:`observation_size`); the
layout is documented in :class:`ua_env.envs.env.UnderactuatedAvoidEnv`. The bounds live
here, below both the envs and :func:`ua_env.evaluate_robustness`, which clips a policy's
observations to them as the envs do.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ua_env.physics.integrator import observation_size
from ua_env.physics.model import Model

if TYPE_CHECKING:  # pragma: no cover - typing only (the scenarios import pymunk)
    from ua_env.scenarios.definition import Scenario

__all__ = ["observation_bounds", "observation_size"]


def observation_bounds(scenario: Scenario, model: Model) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) float32 bounds of the observation box of ``scenario``.

    Angle errors and speeds are bounded by the divergence limits (a state past them ends
    the episode), distances by the sensing range, obstacle velocities by the fastest
    obstacle's motion (at least 1 m/s, so the box never collapses).
    """
    n = model.n
    desired_speed = np.abs(np.asarray(scenario.goal[n:]))
    if scenario.controller.nominal == "quintic":
        delta = np.abs(np.asarray(scenario.goal[:n]) - np.asarray(scenario.start[:n]))
        # The quintic's peak rate is 15/8 of the mean rate.
        desired_speed = np.maximum(desired_speed, 1.875 * delta / model.nominal_duration)
    obstacle_speed = 1.0
    for obstacle in scenario.obstacles:
        motion = obstacle.motion
        if motion.kind == "linear":
            obstacle_speed = max(obstacle_speed, *map(abs, motion.velocity))
        elif motion.kind == "periodic":
            w = 2 * math.pi * motion.frequency
            obstacle_speed = max(obstacle_speed, *(abs(a) * w for a in motion.amplitude))
    reach = model.sensing_range
    high = np.concatenate(
        [
            np.ones(2 * n),
            np.full(n, model.max_angle_error),
            model.max_speed + desired_speed,
            [scenario.horizon],
            np.tile([reach, reach, reach, obstacle_speed, obstacle_speed], n),
        ]
    )
    low = -high
    low[4 * n] = 0.0
    return low.astype(np.float32), high.astype(np.float32)
