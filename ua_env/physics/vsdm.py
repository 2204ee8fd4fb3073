"""The virtual spring-damper model (VSDM), eq. (15)-(18) as docs/physics.md defines it.

For every link segment and obstacle, with P the closest obstacle point, Q the closest link
point, d_m their signed distance and n the unit normal from the obstacle towards the link:
inside the dangerous zone (d_m < d_r)

    e = d_r - d_m,   de/dt = -(v_Q - v_P) . n,   F = k_i e + k_p de/dt,

and the force F n acts at Q, pushing the link away from the obstacle (docs/physics.md fixes the
sign that the paper's eq. (17) and (24)-(26) disagree on). ``v_P`` is the obstacle's own
velocity, so a moving obstacle that approaches the arm compresses the spring faster.

Two ways of turning the force into generalized forces Q_v:

* ``"jacobian"`` (default): Q_v = J_Q^T F n. Column k of J_Q is z x (Q - joint_k) for
  joints k at or before the link, so Q_v,k is the moment of F n about joint k.
* ``"paper"``: eq. (18) read literally: the moment F |A_i Q| sin(beta) of the force about
  the link's proximal joint A_i, applied to that joint alone when it is passive; on an
  active link the force is carried to the nearest passive joint (``Model.nearest_passive``)
  and its moment about that joint is applied there. No other joint feels it.

Outside the zone e = 0 and the model adds nothing. The spring term vanishes at the zone's
boundary, so it is continuous there; the damping term is not (it starts at k_p de/dt as
the link enters). F is not clipped at zero: a link leaving the zone fast is pulled back a
little by the damper, as a real damper would.
"""

from __future__ import annotations

from ua_env.physics.closest_points import link_obstacle_closest, obstacle_motion_at
from ua_env.physics.jit import inline_kernel, kernel
from ua_env.physics.model import FORCE_MODEL_PAPER

__all__ = ["add_virtual_force", "joint_kinematics_into", "min_clearance"]


@inline_kernel
def joint_kinematics_into(model, ws, qd, n):
    """Joint positions ``ws.joints`` and velocities ``ws.joint_vel`` from ``ws.cos_t, sin_t``
    and the absolute rates (left in ``ws.omega``). ``n`` is ``model.n`` (see
    :mod:`ua_env.physics.dynamics` for why it is passed)."""
    x = y = vx = vy = 0.0
    omega = 0.0
    ws.joints[0, 0] = ws.joints[0, 1] = 0.0
    ws.joint_vel[0, 0] = ws.joint_vel[0, 1] = 0.0
    for i in range(n):
        omega += qd[i]
        ws.omega[i] = omega
        lc = model.lengths[i] * ws.cos_t[i]
        ls = model.lengths[i] * ws.sin_t[i]
        x += lc
        y += ls
        vx -= ls * omega
        vy += lc * omega
        ws.joints[i + 1, 0] = x
        ws.joints[i + 1, 1] = y
        ws.joint_vel[i + 1, 0] = vx
        ws.joint_vel[i + 1, 1] = vy


@inline_kernel
def add_virtual_force(model, ws, t, n):
    """Add every link's VSDM generalized force to ``ws.force``; return the clearance.

    Needs ``ws.joints``, ``ws.joint_vel`` and ``ws.omega`` (:func:`joint_kinematics_into`).
    The clearance, the smallest link-obstacle distance (1e300 without obstacles), comes from
    the same distance queries, so the integrator's collision check gets it for nothing.
    """
    d_r = model.danger_distance
    best = 1e300
    for o in range(model.obstacle_shape.shape[0]):
        _, _, ovx, ovy = obstacle_motion_at(model, o, t)
        for i in range(n):
            ax = ws.joints[i, 0]
            ay = ws.joints[i, 1]
            d, px, py, qx, qy, nx, ny = link_obstacle_closest(
                model, o, t, ax, ay, ws.joints[i + 1, 0], ws.joints[i + 1, 1]
            )
            if d < best:
                best = d
            if d >= d_r:
                continue
            # Velocity of the link point Q: v_joint_i + omega_i z x (Q - joint_i).
            vqx = ws.joint_vel[i, 0] - ws.omega[i] * (qy - ay)
            vqy = ws.joint_vel[i, 1] + ws.omega[i] * (qx - ax)
            de_dt = -((vqx - ovx) * nx + (vqy - ovy) * ny)
            magnitude = model.stiffness * (d_r - d) + model.damping * de_dt
            fx = magnitude * nx
            fy = magnitude * ny
            if model.force_model == FORCE_MODEL_PAPER:
                k = model.nearest_passive[i]
                ws.force[k] += (qx - ws.joints[k, 0]) * fy - (qy - ws.joints[k, 1]) * fx
            else:
                for k in range(i + 1):
                    ws.force[k] += (qx - ws.joints[k, 0]) * fy - (qy - ws.joints[k, 1]) * fx
    return best


@kernel
def min_clearance(model, ws, t, n):
    """Smallest signed distance between any link and any obstacle [m] (1e300 if none).

    Needs ``ws.joints`` for the configuration in question. Called once per step at most
    (where the virtual force is off), so it is a call, not inlined: that keeps the inlined
    code of an RK4 stage, and its compile time, smaller.
    """
    best = 1e300
    for o in range(model.obstacle_shape.shape[0]):
        for i in range(n):
            d = link_obstacle_closest(
                model,
                o,
                t,
                ws.joints[i, 0],
                ws.joints[i, 1],
                ws.joints[i + 1, 0],
                ws.joints[i + 1, 1],
            )[0]
            if d < best:
                best = d
    return best


@kernel
def true_min_clearance(model, ws, t, n):
    """:func:`min_clearance` against the *true* obstacles of the physical plant, each
    shifted by ``model.plant_obstacle_offset[o]`` from the one the controller knows.

    The distance of a link to an obstacle moved by d is that of the link moved by -d to
    the obstacle: the links are shifted, the obstacle queries stay the controller's.
    """
    best = 1e300
    offset = model.plant_obstacle_offset
    for o in range(model.obstacle_shape.shape[0]):
        dx = offset[o, 0]
        dy = offset[o, 1]
        for i in range(n):
            d = link_obstacle_closest(
                model,
                o,
                t,
                ws.joints[i, 0] - dx,
                ws.joints[i, 1] - dy,
                ws.joints[i + 1, 0] - dx,
                ws.joints[i + 1, 1] - dy,
            )[0]
            if d < best:
                best = d
    return best
