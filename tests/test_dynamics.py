"""The rigid-body dynamics of the planar n-link chain (docs/physics.md, "The arm").

Independent truths used here, none of them derived from ``ua_env.physics.dynamics``:

* the paper's closed forms for n = 3, eq. (22)-(23), written out below with the two
  typo fixes of docs/physics.md;
* the textbook 2-link formulas;
* M(q) = sum_i m_i Jv_i^T Jv_i + I_i Jw_i^T Jw_i from the centre-of-mass Jacobians, and
  h from the Christoffel symbols of M (finite differences), for any n;
* conservation of kinetic energy without torque or obstacle (our own RK4 loop);
* finite differences of the point position for the point Jacobian.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ua_env.physics.dynamics import ArmDynamics
from ua_env.scenarios.scenario import Arm, load_scenario

PAPER_ARM = load_scenario("paper").arm


def random_arm(rng: np.random.Generator, n: int) -> Arm:
    """An n-link arm with random masses, lengths, centres of mass and inertias."""
    masses = rng.uniform(0.1, 2.0, n)
    lengths = rng.uniform(0.1, 1.0, n)
    com = lengths * rng.uniform(0.0, 1.0, n)
    inertias = rng.uniform(1e-3, 0.2, n) * masses * lengths**2
    return Arm(
        masses=tuple(masses),
        lengths=tuple(lengths),
        com=tuple(com),
        passive=(n - 1,),
        inertias=tuple(inertias),
    )


def paper_closed_form(arm: Arm, q, qd):
    """M and h of the paper's eq. (22)-(23) for n = 3, with the corrections of docs/physics.md."""
    m1, m2, m3 = arm.masses
    l1, l2, _ = arm.lengths
    r1, r2, r3 = arm.com
    i1, i2, i3 = arm.inertias
    # eq. (22)
    a1 = m1 * r1**2 + m2 * l1**2 + m3 * l1**2 + i1
    a2 = m2 * r2**2 + m3 * l2**2 + i2
    a3 = m3 * r3**2 + i3
    b1 = m2 * l1 * r2
    b2 = m3 * l1 * l2
    b3 = m3 * l2 * r3
    b4 = m3 * l1 * r3
    _, q2, q3 = q
    qd1, qd2, qd3 = qd
    c2, c3, c23 = math.cos(q2), math.cos(q3), math.cos(q2 + q3)
    s2, s3, s23 = math.sin(q2), math.sin(q3), math.sin(q2 + q3)
    # eq. (23)
    m11 = a1 + a2 + a3 + 2 * b1 * c2 + 2 * b2 * c2 + 2 * b3 * c3 + 2 * b4 * c23
    m12 = a2 + a3 + (b1 + b2) * c2 + 2 * b3 * c3 + b4 * c23
    # The paper prints m22 twice; the first, "a2 + a3 + b3 cos q3", is wrong (docs/physics.md,
    # "The paper's 3-link arm"). The second one is right:
    m22 = a2 + a3 + 2 * b3 * c3
    m13 = a3 + b3 * c3 + b4 * c23
    m23 = a3 + b3 * c3
    m33 = a3
    mass = np.array([[m11, m12, m13], [m12, m22, m23], [m13, m23, m33]])
    h1 = (
        -b4 * (qd2 + qd3) * (2 * qd1 + qd2 + qd3) * s23
        - (2 * qd1 + qd2) * qd2 * (b1 + b2) * s2
        # The paper's last factor here is "a3"; it must be qdot3 (docs/physics.md):
        - b3 * (2 * qd1 + 2 * qd2 + qd3) * qd3 * s3
    )
    h2 = (
        qd1**2 * ((b1 + b2) * s2 + b4 * s23)
        - 2 * b3 * qd1 * qd3 * s3
        - 2 * b3 * qd2 * qd3 * s3
        - b3 * qd3**2 * s3
    )
    h3 = qd1**2 * (b3 * s3 + b4 * s23) + 2 * qd1 * qd2 * b3 * s3 + b3 * qd2**2 * s3
    return mass, np.array([h1, h2, h3])


def com_jacobian_mass(arm: Arm, q) -> np.ndarray:
    """M = sum_i m_i Jv_i^T Jv_i + I_i Jw_i^T Jw_i, the Jacobians written out by hand."""
    n = arm.n_joints
    theta = np.cumsum(q)
    mass = np.zeros((n, n))
    for i in range(n):
        # position of the centre of mass of link i, and its derivative w.r.t. theta_j
        dpos = np.zeros((2, n))  # d(com_i)/d(theta_j)
        for j in range(i + 1):
            lever = arm.lengths[j] if j < i else arm.com[i]
            dpos[:, j] = lever * np.array([-math.sin(theta[j]), math.cos(theta[j])])
        jv = dpos @ np.tril(np.ones((n, n)))  # chain rule: theta = T q
        jw = np.zeros(n)
        jw[: i + 1] = 1.0  # omega_i = qdot_0 + ... + qdot_i
        mass += arm.masses[i] * jv.T @ jv + arm.inertias[i] * np.outer(jw, jw)
    return mass


# ---------------------------------------------------------------------------------------
# (a) the paper's closed forms
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["paper", "random"])
def test_mass_and_bias_match_paper_closed_form(which):
    rng = np.random.default_rng(22 if which == "paper" else 23)
    for _ in range(200):
        arm = PAPER_ARM if which == "paper" else random_arm(rng, 3)
        dyn = ArmDynamics(arm)
        q = rng.uniform(-math.pi, math.pi, 3)
        qd = rng.uniform(-5.0, 5.0, 3)
        mass, bias = paper_closed_form(arm, q, qd)
        scale = float(np.abs(mass).max())
        np.testing.assert_allclose(dyn.mass_matrix(q), mass, rtol=0, atol=1e-12 * scale)
        bscale = max(1.0, float(np.abs(bias).max()))
        np.testing.assert_allclose(dyn.bias_forces(q, qd), bias, rtol=0, atol=1e-12 * bscale)


def test_paper_arm_uses_uniform_rod_inertia():
    # docs/physics.md, "Link inertia": the paper gives no inertia, the default is m l^2 / 12.
    for m, length, inertia in zip(
        PAPER_ARM.masses, PAPER_ARM.lengths, PAPER_ARM.inertias, strict=True
    ):
        assert inertia == pytest.approx(m * length**2 / 12, rel=1e-12)
        assert inertia == pytest.approx(2.25e-3, rel=1e-12)
    # a3 / b3 = 2/3 for the paper's arm: the singularity at cos q3 = -2/3 of docs/physics.md.
    dyn = ArmDynamics(PAPER_ARM)
    q3 = math.acos(-2.0 / 3.0)
    assert dyn.mass_matrix([0.3, -0.7, q3])[2, 1] == pytest.approx(0.0, abs=1e-15)


# ---------------------------------------------------------------------------------------
# (b) symmetric positive definite, and the general n against an independent derivation
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
def test_mass_matrix_symmetric_positive_definite(n):
    rng = np.random.default_rng(100 + n)
    for _ in range(50):
        arm = random_arm(rng, n)
        dyn = ArmDynamics(arm)
        q = rng.uniform(-2 * math.pi, 2 * math.pi, n)
        mass = dyn.mass_matrix(q)
        assert mass.shape == (n, n)
        np.testing.assert_allclose(mass, mass.T, rtol=0, atol=1e-15 * np.abs(mass).max())
        assert np.linalg.eigvalsh(mass).min() > 0.0
        np.linalg.cholesky(mass)  # raises if not positive definite


@pytest.mark.parametrize("n", [2, 4, 5, 6])
def test_mass_matrix_matches_com_jacobians(n):
    rng = np.random.default_rng(200 + n)
    for _ in range(30):
        arm = random_arm(rng, n)
        q = rng.uniform(-math.pi, math.pi, n)
        expected = com_jacobian_mass(arm, q)
        np.testing.assert_allclose(
            ArmDynamics(arm).mass_matrix(q), expected, rtol=0, atol=1e-12 * np.abs(expected).max()
        )


@pytest.mark.parametrize("n", [2, 4, 5])
def test_bias_forces_match_christoffel_symbols(n):
    """h_i = sum_jk (dM_ij/dq_k - 1/2 dM_jk/dq_i) qd_j qd_k, with central differences."""
    rng = np.random.default_rng(300 + n)
    eps = 1e-6
    for _ in range(10):
        arm = random_arm(rng, n)
        dyn = ArmDynamics(arm)
        q = rng.uniform(-math.pi, math.pi, n)
        qd = rng.uniform(-3.0, 3.0, n)
        dmass = np.zeros((n, n, n))  # dmass[k] = dM/dq_k
        for k in range(n):
            step = np.zeros(n)
            step[k] = eps
            dmass[k] = (dyn.mass_matrix(q + step) - dyn.mass_matrix(q - step)) / (2 * eps)
        expected = np.einsum("kij,j,k->i", dmass, qd, qd) - 0.5 * np.einsum(
            "ijk,j,k->i", dmass, qd, qd
        )
        scale = max(1e-3, float(np.abs(expected).max()))
        np.testing.assert_allclose(dyn.bias_forces(q, qd), expected, rtol=0, atol=1e-7 * scale)


def test_bias_forces_vanish_at_rest_and_scale_quadratically():
    rng = np.random.default_rng(5)
    dyn = ArmDynamics(random_arm(rng, 4))
    q = rng.uniform(-math.pi, math.pi, 4)
    qd = rng.uniform(-2.0, 2.0, 4)
    np.testing.assert_array_equal(dyn.bias_forces(q, np.zeros(4)), np.zeros(4))
    np.testing.assert_allclose(dyn.bias_forces(q, 3 * qd), 9 * dyn.bias_forces(q, qd), rtol=1e-12)


def test_shape_errors():
    dyn = ArmDynamics(PAPER_ARM)
    with pytest.raises(ValueError, match="shape"):
        dyn.mass_matrix([0.0, 0.0])
    with pytest.raises(ValueError, match="shape"):
        dyn.bias_forces([0.0, 0.0, 0.0], [0.0, 0.0])


# ---------------------------------------------------------------------------------------
# (c) energy conservation without torque and obstacle
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(("n", "seed"), [(3, 31), (5, 51)])
def test_free_motion_conserves_kinetic_energy(n, seed):
    rng = np.random.default_rng(seed)
    dyn = ArmDynamics(random_arm(rng, n))
    q = rng.uniform(-math.pi, math.pi, n)
    qd = rng.uniform(-0.75, 0.75, n)

    def deriv(x):
        qq, vv = x[:n], x[n:]
        acc = -np.linalg.solve(dyn.mass_matrix(qq), dyn.bias_forces(qq, vv))
        return np.concatenate([vv, acc])

    h = 1e-3
    x = np.concatenate([q, qd])
    energy0 = dyn.kinetic_energy(q, qd)
    worst = 0.0
    for step in range(10_000):  # 10 s
        k1 = deriv(x)
        k2 = deriv(x + 0.5 * h * k1)
        k3 = deriv(x + 0.5 * h * k2)
        k4 = deriv(x + h * k3)
        x = x + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
        if step % 100 == 99:
            worst = max(worst, abs(dyn.kinetic_energy(x[:n], x[n:]) - energy0) / energy0)
    assert worst < 1e-8
    # The motion was not trivial: the configuration changed a lot.
    assert np.abs(x[:n] - q).max() > 1.0


def test_kinetic_energy_is_quadratic_form():
    rng = np.random.default_rng(7)
    dyn = ArmDynamics(random_arm(rng, 3))
    q, qd = rng.normal(size=3), rng.normal(size=3)
    assert dyn.kinetic_energy(q, qd) == pytest.approx(0.5 * qd @ dyn.mass_matrix(q) @ qd, rel=1e-14)


# ---------------------------------------------------------------------------------------
# (d) kinematics
# ---------------------------------------------------------------------------------------


def test_joint_positions_straight_arm_along_x_and_y():
    arm = Arm(masses=(1.0, 1.0, 1.0), lengths=(0.5, 0.3, 0.2), com=(0.25, 0.15, 0.1), passive=(2,))
    dyn = ArmDynamics(arm)
    np.testing.assert_allclose(
        dyn.joint_positions([0.0, 0.0, 0.0]),
        [[0.0, 0.0], [0.5, 0.0], [0.8, 0.0], [1.0, 0.0]],
        atol=1e-15,
    )
    np.testing.assert_allclose(
        dyn.joint_positions([math.pi / 2, 0.0, 0.0]),
        [[0.0, 0.0], [0.0, 0.5], [0.0, 0.8], [0.0, 1.0]],
        atol=1e-15,
    )
    # Relative angles: an L-shape, then a U-turn.
    np.testing.assert_allclose(
        dyn.joint_positions([0.0, math.pi / 2, math.pi / 2]),
        [[0.0, 0.0], [0.5, 0.0], [0.5, 0.3], [0.3, 0.3]],
        atol=1e-15,
    )
    np.testing.assert_allclose(
        dyn.joint_positions([math.pi, 0.0, -math.pi / 2]),
        [[0.0, 0.0], [-0.5, 0.0], [-0.8, 0.0], [-0.8, 0.2]],
        atol=1e-15,
    )


def test_point_on_link():
    dyn = ArmDynamics(PAPER_ARM)
    np.testing.assert_allclose(dyn.point([0.0, 0.0, 0.0], 1, 0.1), [0.4, 0.0], atol=1e-15)
    np.testing.assert_allclose(dyn.point([0.0, math.pi / 2, 0.0], 2, 0.3), [0.3, 0.6], atol=1e-15)
    # distance 0 is the proximal joint, distance l the distal one
    q = np.array([0.4, -1.1, 2.0])
    joints = dyn.joint_positions(q)
    for link in range(3):
        np.testing.assert_allclose(dyn.point(q, link, 0.0), joints[link], atol=1e-15)
        np.testing.assert_allclose(dyn.point(q, link, 0.3), joints[link + 1], atol=1e-15)


@pytest.mark.parametrize("n", [2, 3, 5])
def test_point_jacobian_matches_finite_differences(n):
    rng = np.random.default_rng(400 + n)
    eps = 1e-6
    for _ in range(20):
        arm = random_arm(rng, n)
        dyn = ArmDynamics(arm)
        q = rng.uniform(-math.pi, math.pi, n)
        link = int(rng.integers(n))
        distance = float(rng.uniform(0.0, arm.lengths[link]))
        fd = np.zeros((2, n))
        for k in range(n):
            step = np.zeros(n)
            step[k] = eps
            fd[:, k] = (
                dyn.point(q + step, link, distance) - dyn.point(q - step, link, distance)
            ) / (2 * eps)
        jac = dyn.point_jacobian(q, link, distance)
        assert jac.shape == (2, n)
        np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-8)
        # Joints beyond the link do not move the point.
        np.testing.assert_array_equal(jac[:, link + 1 :], 0.0)


# ---------------------------------------------------------------------------------------
# (e) the textbook 2-link arm
# ---------------------------------------------------------------------------------------


def test_two_link_textbook_formulas():
    rng = np.random.default_rng(2)
    for _ in range(100):
        m1, m2 = rng.uniform(0.1, 3.0, 2)
        l1, l2 = rng.uniform(0.1, 1.0, 2)
        r1, r2 = l1 * rng.uniform(), l2 * rng.uniform()
        i1, i2 = rng.uniform(0.0, 0.5, 2)
        arm = Arm(masses=(m1, m2), lengths=(l1, l2), com=(r1, r2), passive=(1,), inertias=(i1, i2))
        dyn = ArmDynamics(arm)
        q = rng.uniform(-math.pi, math.pi, 2)
        qd = rng.uniform(-4.0, 4.0, 2)
        c2, s2 = math.cos(q[1]), math.sin(q[1])
        m11 = m1 * r1**2 + m2 * (l1**2 + r2**2 + 2 * l1 * r2 * c2) + i1 + i2
        m12 = m2 * (r2**2 + l1 * r2 * c2) + i2
        m22 = m2 * r2**2 + i2
        hh = m2 * l1 * r2 * s2
        h1 = -hh * (2 * qd[0] * qd[1] + qd[1] ** 2)
        h2 = hh * qd[0] ** 2
        np.testing.assert_allclose(
            dyn.mass_matrix(q), [[m11, m12], [m12, m22]], rtol=0, atol=1e-12 * m11
        )
        np.testing.assert_allclose(
            dyn.bias_forces(q, qd), [h1, h2], rtol=0, atol=1e-12 * max(1.0, abs(hh) * 32)
        )
