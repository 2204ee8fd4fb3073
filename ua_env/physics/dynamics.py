"""Rigid-body dynamics of the planar n-link chain (docs/physics.md, "The arm").

With absolute link angles ``theta = T q`` (``T`` the lower-triangular matrix of ones) and the
constant coupling matrix

    A_jk = sum over i >= max(j, k) of m_i L_ij L_ik,   L_ij = l_j (j < i), r_i (j = i), 0 (j > i)

the equations of motion in relative coordinates are

    D_jk = A_jk cos(theta_j - theta_k) + I_j delta_jk,   S_jk = A_jk sin(theta_j - theta_k)
    M(q) = T^T D T,   h(q, qdot) = T^T (S (T qdot)^2),   M qddot + h = tau + Q_v.

Everything here is compiled with numba and written against preallocated output arrays, so the
scalar env, :func:`ua_env.simulate` and the batch engine all run exactly this code. The
functions take ``cos_t, sin_t``: cosines and sines of the *absolute* angles, computed once per
state by :func:`absolute_trig` (the differences follow from products, which saves the
trigonometric calls that dominate the cost of a step).

The kernels take the number of links ``n`` as an argument rather than reading it from an
array's shape: a compiled caller that passes a constant gets every loop over the links
unrolled into straight-line code (see :func:`ua_env.physics.integrator.advance`), from this same
source.

:class:`ArmDynamics` wraps the kernels for interactive use and for tests.
"""

from __future__ import annotations

import math

import numpy as np

from ua_env.physics.jit import inline_kernel

__all__ = [
    "ArmDynamics",
    "absolute_trig",
    "bias_forces_into",
    "coupling_matrix",
    "joint_positions_into",
    "mass_matrix_into",
]


def coupling_matrix(masses, lengths, coms) -> np.ndarray:
    """The constant matrix A of docs/physics.md ("Equations of motion, any n") [kg m^2]."""
    masses = np.asarray(masses, dtype=np.float64)
    lengths = np.asarray(lengths, dtype=np.float64)
    coms = np.asarray(coms, dtype=np.float64)
    n = masses.size
    lever = np.zeros((n, n))  # lever[i, j] = L_ij
    for i in range(n):
        lever[i, :i] = lengths[:i]
        lever[i, i] = coms[i]
    return np.einsum("i,ij,ik->jk", masses, lever, lever)


@inline_kernel
def absolute_trig(q, cos_t, sin_t, n):
    """Fill cos_t, sin_t with the cosines and sines of the absolute angles theta = T q.

    Reads q[:n] only, so q may be the whole state (q, qdot).
    """
    theta = 0.0
    for i in range(n):
        theta += q[i]
        cos_t[i] = math.cos(theta)
        sin_t[i] = math.sin(theta)


@inline_kernel
def mass_matrix_into(coupling, inertias, cos_t, sin_t, out, n):
    """out = M(q) = T^T D T, computed with suffix sums in O(n^2)."""
    # out[j, b] first holds sum over k >= b of D_jk (row suffix sums of D) ...
    for j in range(n):
        acc = 0.0
        for k in range(n - 1, -1, -1):
            d = coupling[j, k] * (cos_t[j] * cos_t[k] + sin_t[j] * sin_t[k])
            if j == k:
                d += inertias[j]
            acc += d
            out[j, k] = acc
    # ... then column suffix sums over j >= a give T^T D T.
    for b in range(n):
        acc = 0.0
        for a in range(n - 1, -1, -1):
            acc += out[a, b]
            out[a, b] = acc


@inline_kernel
def bias_forces_into(coupling, cos_t, sin_t, qdot, omega_sq, out, n):
    """out = h(q, qdot) = T^T (S omega^2): Coriolis and centrifugal terms [N m].

    ``omega_sq`` is scratch of length n (it ends holding the squared absolute rates).
    """
    acc = 0.0
    for i in range(n):
        acc += qdot[i]
        omega_sq[i] = acc * acc
    # g_j = sum_k A_jk sin(theta_j - theta_k) omega_k^2, then h_a = sum over j >= a of g_j.
    total = 0.0
    for j in range(n - 1, -1, -1):
        g = 0.0
        for k in range(n):
            g += coupling[j, k] * (sin_t[j] * cos_t[k] - cos_t[j] * sin_t[k]) * omega_sq[k]
        total += g
        out[j] = total


@inline_kernel
def joint_positions_into(lengths, cos_t, sin_t, out, n):
    """out[i] = position of joint i (out[0] is the base, out[n] the tip) [m]; shape (n+1, 2)."""
    x = 0.0
    y = 0.0
    out[0, 0] = 0.0
    out[0, 1] = 0.0
    for i in range(n):
        x += lengths[i] * cos_t[i]
        y += lengths[i] * sin_t[i]
        out[i + 1, 0] = x
        out[i + 1, 1] = y


class ArmDynamics:
    """The dynamics of one :class:`~ua_env.scenarios.scenario.Arm`, evaluated at single states.

    A convenience for users and tests; the hot loops call the kernels directly. ``arm`` is
    anything with the attributes of an ``Arm`` (``n_joints``, ``masses``, ``lengths``,
    ``com``, ``inertias``): the physics core does not import the scenario package.

    >>> from ua_env import load_scenario
    >>> dyn = ArmDynamics(load_scenario("paper").arm)
    >>> dyn.mass_matrix([0.0, 0.0, 0.0]).shape
    (3, 3)
    """

    def __init__(self, arm):
        self.arm = arm
        self.n = arm.n_joints
        self.lengths = np.asarray(arm.lengths, dtype=np.float64)
        self.inertias = np.asarray(arm.inertias, dtype=np.float64)
        self.coupling = coupling_matrix(arm.masses, arm.lengths, arm.com)

    def _trig(self, q):
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (self.n,):
            raise ValueError(f"q must have shape ({self.n},), got {q.shape}")
        c = np.empty(self.n)
        s = np.empty(self.n)
        absolute_trig(q, c, s, self.n)
        return c, s

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) [kg m^2], symmetric positive definite."""
        c, s = self._trig(q)
        out = np.empty((self.n, self.n))
        mass_matrix_into(self.coupling, self.inertias, c, s, out, self.n)
        return out

    def bias_forces(self, q, qdot) -> np.ndarray:
        """h(q, qdot) [N m]."""
        c, s = self._trig(q)
        qdot = np.asarray(qdot, dtype=np.float64)
        if qdot.shape != (self.n,):
            raise ValueError(f"qdot must have shape ({self.n},), got {qdot.shape}")
        out = np.empty(self.n)
        bias_forces_into(self.coupling, c, s, qdot, np.empty(self.n), out, self.n)
        return out

    def kinetic_energy(self, q, qdot) -> float:
        """qdot^T M(q) qdot / 2 [J]."""
        qdot = np.asarray(qdot, dtype=np.float64)
        return 0.5 * float(qdot @ self.mass_matrix(q) @ qdot)

    def joint_positions(self, q) -> np.ndarray:
        """Positions of the joints and the tip, shape (n+1, 2) [m]."""
        c, s = self._trig(q)
        out = np.empty((self.n + 1, 2))
        joint_positions_into(self.lengths, c, s, out, self.n)
        return out

    def point(self, q, link: int, distance: float) -> np.ndarray:
        """Position of the point ``distance`` [m] along ``link`` from its proximal joint."""
        c, s = self._trig(q)
        joints = self.joint_positions(q)
        return joints[link] + distance * np.array([c[link], s[link]])

    def point_jacobian(self, q, link: int, distance: float) -> np.ndarray:
        """J = d(point)/dq in relative coordinates, shape (2, n).

        Column k is z x (point - joint_k) for k <= link and zero beyond: a revolute joint
        moves every point distal to it on a circle about itself.
        """
        p = self.point(q, link, distance)
        joints = self.joint_positions(q)
        jac = np.zeros((2, self.n))
        for k in range(link + 1):
            jac[0, k] = -(p[1] - joints[k, 1])
            jac[1, k] = p[0] - joints[k, 0]
        return jac
