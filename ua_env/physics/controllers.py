"""Partly stable controllers (PSC), eq. (19), and the desired motion they track.

For an arm with n joints and m actuators there is one PSC for every choice S of m
coordinates out of n, numbered in lexicographic order of S (see
:func:`ua_env.physics.model.psc_subsets`). Under PSC S each controlled coordinate follows

    qddot_i = qddot_id + kv_i (qdot_id - qdot_i) + kp_i (q_id - q_i),        i in S,

and the free coordinates F follow from the passive rows P of the dynamics,

    M_PS qddot_S + M_PF qddot_F + h_P = Q_v,P   ->   qddot_F = M_PF^-1 (Q_v,P - h_P - M_PS qddot_S).

The actuated torques then follow from the actuated rows; they are reported, they do not
change the motion.

**Admissibility.** M_PF may be singular (for the paper's arm, PSC 1's M_PF = a3 + b3 cos q3
vanishes at cos q3 = -2/3). ua-env measures how close it is by the amplification

    kappa = || M_PF^-1 M_PP ||_inf,

the factor by which the passive block of PSC S scales the accelerations relative to the
passive joints' own inertia. kappa is scale-free, equals 1 for the PSC that controls every
actuated joint (S = A, F = P), and grows without bound at a singularity. A PSC is
*inadmissible* where kappa exceeds ``Controller.singularity_limit`` (default 10); the env masks
it, and a rollout in which it is active there ends with outcome "singular".
"""

from __future__ import annotations

import math

from ua_env.physics.jit import inline_kernel
from ua_env.physics.model import NOMINAL_QUINTIC

__all__ = [
    "SINGULAR_BLOCK",
    "actuated_torques_into",
    "desired_motion_into",
    "psc_accelerations",
]

#: amplification() returns this when M_PF has an exactly zero pivot.
SINGULAR_BLOCK = math.inf


@inline_kernel
def desired_motion_into(model, t, q_des, qd_des, qdd_des):
    """The desired q_d(t), qdot_d(t), qddot_d(t) of eq. (19).

    "setpoint": the goal, constant. "quintic": the rest-to-rest polynomial
    s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 from start to goal over ``nominal_duration``,
    then held at the goal.
    """
    n = model.n
    if model.nominal == NOMINAL_QUINTIC:
        duration = model.nominal_duration
        tau = t / duration
        if tau >= 1.0:
            s, ds, dds = 1.0, 0.0, 0.0
        else:
            tau2 = tau * tau
            s = tau2 * tau * (10.0 - 15.0 * tau + 6.0 * tau2)
            ds = 30.0 * tau2 * (1.0 - tau) * (1.0 - tau) / duration
            dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (duration * duration)
        for i in range(n):
            delta = model.goal[i] - model.start[i]
            q_des[i] = model.start[i] + delta * s
            qd_des[i] = delta * ds
            qdd_des[i] = delta * dds
    else:
        for i in range(n):
            q_des[i] = model.goal[i]
            qd_des[i] = model.goal[n + i]
            qdd_des[i] = 0.0


@inline_kernel
def _solve_passive_block(block, p):
    """Gauss-Jordan elimination with partial pivoting on [M_PF | M_PP | rhs] (p rows).

    Afterwards columns p..2p-1 hold M_PF^-1 M_PP and column 2p holds M_PF^-1 rhs.
    Returns False for an exactly zero pivot.
    """
    width = 2 * p + 1
    for col in range(p):
        pivot = col
        best = abs(block[col, col])
        for r in range(col + 1, p):
            if abs(block[r, col]) > best:
                best = abs(block[r, col])
                pivot = r
        if best == 0.0:
            return False
        if pivot != col:
            for c in range(width):
                tmp = block[col, c]
                block[col, c] = block[pivot, c]
                block[pivot, c] = tmp
        inv = 1.0 / block[col, col]
        for c in range(width):
            block[col, c] *= inv
        for r in range(p):
            if r != col:
                factor = block[r, col]
                if factor != 0.0:
                    for c in range(width):
                        block[r, c] -= factor * block[col, c]
    return True


@inline_kernel
def psc_accelerations(model, ws, psc, q, qd, n, m):
    """Fill ``ws.qdd`` with the accelerations under PSC ``psc``; return its amplification.

    Needs ``ws.mass``, ``ws.bias``, ``ws.force`` and the desired motion already in ``ws``.
    The return value kappa is ``inf`` for an exactly singular block; the caller compares it
    with ``model.singularity_limit``. ``ws.qdd`` is filled only for finite kappa. ``n`` and
    ``m`` are ``model.n`` and ``model.m``, passed so that a caller may make them constants
    (see :mod:`ua_env.physics.dynamics`).
    """
    p = n - m
    controlled = model.psc_controlled[psc]
    free = model.psc_free[psc]
    for idx in range(m):
        i = controlled[idx]
        ws.qdd[i] = (
            ws.qdd_des[i]
            + model.kv[i] * (ws.qd_des[i] - qd[i])
            + model.kp[i] * (ws.q_des[i] - q[i])
        )
    block = ws.block
    for a in range(p):
        row = model.passive[a]
        rhs = ws.force[row] - ws.bias[row]
        for idx in range(m):
            j = controlled[idx]
            rhs -= ws.mass[row, j] * ws.qdd[j]
        for b in range(p):
            block[a, b] = ws.mass[row, free[b]]
            block[a, p + b] = ws.mass[row, model.passive[b]]
        block[a, 2 * p] = rhs
    if not _solve_passive_block(block, p):
        return SINGULAR_BLOCK
    kappa = 0.0
    for a in range(p):
        row_sum = 0.0
        for b in range(p):
            row_sum += abs(block[a, p + b])
        kappa = max(kappa, row_sum)
    for b in range(p):
        ws.qdd[free[b]] = block[b, 2 * p]
    return kappa


@inline_kernel
def actuated_torques_into(model, ws, out):
    """tau_A = (M qddot + h - Q_v)_A from the last evaluation's workspace [N m]."""
    for idx in range(model.m):
        a = model.active[idx]
        tau = ws.bias[a] - ws.force[a]
        for j in range(model.n):
            tau += ws.mass[a, j] * ws.qdd[j]
        out[idx] = tau
