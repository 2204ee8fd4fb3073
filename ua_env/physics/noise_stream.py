"""The counter-based noise stream of the physical plant (docs/robustness.md).

Every draw is a hash (Sebastiano Vigna's splitmix64) of a seed, a step index and a channel,
so a rollout's noise does not depend on threads, on batch order or on which rollouts ran
before it: :func:`standard_normal` per step and channel (the measurement and torque noise),
:func:`standard_uniform`, and :func:`pulse_table`, the torque pulses of one plant, drawn once
from channels above every step's noise channels.
"""

from __future__ import annotations

import math

import numpy as np

from ua_env.physics.jit import inline_kernel, kernel

__all__ = ["PULSE_CHANNEL", "pulse_fields", "pulse_table", "standard_normal", "standard_uniform"]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_TO_UNIT = 2.0**-53


@inline_kernel
def _splitmix64(z):
    """Sebastiano Vigna's splitmix64 finaliser: a bijective 64-bit mix."""
    z = z + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@inline_kernel
def _hash(seed, step, channel):
    return _splitmix64(_splitmix64(_splitmix64(np.uint64(seed)) ^ np.uint64(step)) ^ channel)


@kernel
def standard_normal(seed, step, channel):
    """A standard normal draw named by (seed, step, channel), all non-negative integers.

    Box-Muller on two uniforms hashed from (seed, step, 2 channel) and (.., 2 channel + 1).
    """
    c = np.uint64(2) * np.uint64(channel)
    u1 = (float(_hash(seed, step, c) >> np.uint64(11)) + 1.0) * _TO_UNIT  # (0, 1]
    u2 = float(_hash(seed, step, c + np.uint64(1)) >> np.uint64(11)) * _TO_UNIT  # [0, 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@kernel
def standard_uniform(seed, step, channel):
    """A uniform draw in [0, 1) named by (seed, step, channel): the top 53 bits of the hash."""
    return float(_hash(seed, step, np.uint64(channel)) >> np.uint64(11)) * _TO_UNIT


#: The channels of the torque pulses' draws (at step 0): far above any step's noise channels.
PULSE_CHANNEL = 2**32


def pulse_table(seed: int, count: int, amplitude: float, n_joints: int, horizon: float):
    """The torque pulses of the noise stream ``seed``: ``(times, amplitudes)``, each
    (count, n_joints). Pulse p of joint i is centred at ``horizon * U(c)`` with the sign
    of ``U(c + 1) - 1/2`` times ``amplitude``, U the uniform :func:`standard_uniform` of
    (seed, 0, c) and c = PULSE_CHANNEL + 2 (p n + i)."""
    times = np.empty((count, n_joints))
    amplitudes = np.empty((count, n_joints))
    for p in range(count):
        for i in range(n_joints):
            c = PULSE_CHANNEL + 2 * (p * n_joints + i)
            times[p, i] = horizon * standard_uniform(seed, 0, c)
            amplitudes[p, i] = amplitude if standard_uniform(seed, 0, c + 1) >= 0.5 else -amplitude
    return times, amplitudes


def pulse_fields(seed: int, count: int, amplitude: float, width: float, n_joints: int,
                 horizon: float) -> dict[str, np.ndarray | float]:  # fmt: skip
    """The compiled model's pulse fields (``pulse_time``, ``pulse_amplitude``,
    ``pulse_width``) of ``count`` pulses per joint (none if ``count`` or ``amplitude`` is 0)."""
    if not (count and amplitude):
        empty = np.zeros((0, n_joints))
        return {"pulse_time": empty, "pulse_amplitude": empty.copy(), "pulse_width": 1.0}
    times, amplitudes = pulse_table(seed, count, amplitude, n_joints, horizon)
    return {"pulse_time": times, "pulse_amplitude": amplitudes, "pulse_width": float(width)}
