"""The observation vector of the envs and of closed-loop policies: its size, its values
and its bounds.

The values are computed in compiled code by :func:`observe_into` (every env and
:func:`ua_env.evaluate_robustness` call it); the layout is documented in
:class:`ua_env.envs.env.UnderactuatedAvoidEnv`. The bounds live here too, below both the
envs and :func:`ua_env.evaluate_robustness`, which clips a policy's observations to them as
the envs do.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ua_env.physics.closest_points import link_obstacle_closest, obstacle_motion_at
from ua_env.physics.controllers import desired_motion_into
from ua_env.physics.dynamics import absolute_trig, joint_positions_into
from ua_env.physics.jit import kernel
from ua_env.physics.model import Model

if TYPE_CHECKING:  # pragma: no cover - typing only (the scenarios import pymunk)
    from ua_env.scenarios.definition import Scenario

__all__ = ["observation_bounds", "observation_size", "observe_into"]


def observation_size(n_joints: int) -> int:
    """Length of the vector :func:`observe_into` writes for an arm of ``n_joints``: 9 n + 1."""
    return 9 * n_joints + 1


@kernel
def observe_into(model, ws, t, x, out):
    """The env's observation at (t, x), float64, :func:`observation_size` entries, layout as
    in the env's docstring::

        [sin q (n), cos q (n), q - q_d(t) (n), qdot (n), time left (1),
         per link: (P - Q)_x, (P - Q)_y, d, v_obstacle_x, v_obstacle_y  (5 n)]

    with the nearest obstacle of each link, saturated at the sensing range.
    """
    n = model.n
    desired_motion_into(model, t, ws.q_des, ws.qd_des, ws.qdd_des)
    for i in range(n):
        out[i] = math.sin(x[i])
        out[n + i] = math.cos(x[i])
        out[2 * n + i] = x[i] - ws.q_des[i]
        out[3 * n + i] = x[n + i]
    out[4 * n] = model.n_steps * model.time_step - t
    absolute_trig(x, ws.cos_t, ws.sin_t, n)
    joint_positions_into(model.lengths, ws.cos_t, ws.sin_t, ws.joints, n)
    reach = model.sensing_range
    base = 4 * n + 1
    for i in range(n):
        best = math.inf
        fx = fy = vx = vy = 0.0
        for o in range(model.obstacle_shape.shape[0]):
            d, px, py, qx, qy, _, _ = link_obstacle_closest(
                model,
                o,
                t,
                ws.joints[i, 0],
                ws.joints[i, 1],
                ws.joints[i + 1, 0],
                ws.joints[i + 1, 1],
            )
            if d < best:
                best = d
                fx = px - qx
                fy = py - qy
                _, _, vx, vy = obstacle_motion_at(model, o, t)
        if best > reach:
            # Saturate: keep the direction, shrink the offset to the sensing range.
            length = math.sqrt(fx * fx + fy * fy)
            if length > 0.0 and math.isfinite(best):
                fx *= reach / length
                fy *= reach / length
            else:
                fx = fy = 0.0
            best = reach
        out[base + 5 * i] = fx
        out[base + 5 * i + 1] = fy
        out[base + 5 * i + 2] = best
        out[base + 5 * i + 3] = vx
        out[base + 5 * i + 4] = vy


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
