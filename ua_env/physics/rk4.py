"""The arithmetic of one classic Runge-Kutta step, shared by every integrator in ua-env.

The closed loop (:func:`ua_env.physics.integrator.rk4_step`) and the open-loop plant
(:func:`ua_env.physics.plant.integrate_plant`) differ in their derivative only; both form
the stages and the final weighted sum here, so the two integrate by the same formula.
"""

from __future__ import annotations

from ua_env.physics.jit import inline_kernel

__all__ = ["rk4_combine_into", "rk4_stage_into", "rk4_stage_time"]


@inline_kernel
def rk4_stage_time(t, h, s):
    """Time of stage ``s`` (0..3) of the step of length ``h`` that starts at ``t``."""
    return t if s == 0 else (t + h if s == 3 else t + 0.5 * h)


@inline_kernel
def rk4_stage_into(x, slopes, s, h, stage, size):
    """stage = x + c_s h k_s, the state at which stage s + 1 evaluates (s = 0, 1, 2)."""
    frac = h if s == 2 else 0.5 * h
    for i in range(size):
        stage[i] = x[i] + frac * slopes[s, i]


@inline_kernel
def rk4_combine_into(x, slopes, h, out, size):
    """out = x + h/6 (k1 + 2 k2 + 2 k3 + k4)."""
    for i in range(size):
        out[i] = x[i] + (h / 6.0) * (
            slopes[0, i] + 2.0 * slopes[1, i] + 2.0 * slopes[2, i] + slopes[3, i]
        )
