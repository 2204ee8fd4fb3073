"""Forward kinematics of the planar arm: where its joints are (docs/physics.md, "The arm").

Plain Python on numpy, importing nothing of ua-env, so that the scene and the figures place
an arm without the compiled physics core. The arithmetic is that of the compiled
:func:`ua_env.physics.dynamics.joint_positions_into` after
:func:`~ua_env.physics.dynamics.absolute_trig`, operation for operation, so both give the
same positions to the last bit (``tests/test_kinematics.py``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["joint_positions"]


def joint_positions(lengths: Sequence[float], q: Sequence[float]) -> np.ndarray:
    """Positions [m] of the joints of an arm of link ``lengths`` at relative joint angles
    ``q`` [rad], base (the origin) first and the tip last: shape (n+1, 2)."""
    lengths = np.asarray(lengths, dtype=np.float64)
    n = lengths.shape[0]
    q = np.asarray(q, dtype=np.float64)
    if q.shape != (n,):
        raise ValueError(f"q must have shape ({n},), got {q.shape}")
    out = np.zeros((n + 1, 2))
    theta = x = y = 0.0
    for i in range(n):
        theta += float(q[i])  # absolute angle of link i
        x += float(lengths[i]) * math.cos(theta)
        y += float(lengths[i]) * math.sin(theta)
        out[i + 1] = (x, y)
    return out
