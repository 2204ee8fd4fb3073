"""Partly stable controllers (docs/physics.md, "Partly stable controllers") and the
closed-loop accelerations.

The checks rebuild everything from the equations, not from ``ua_env.physics.controllers``:

* each controlled coordinate follows eq. (19) exactly;
* tau = M qddot + h - Q_v vanishes at the passive joints and equals the reported actuated
  torques at the active ones (also with the virtual force on, near the obstacle, where Q_v
  is recomputed here from eq. (15)-(16) and the point Jacobian);
* the amplification of the paper arm's PSC 1 against its hand formula a3 / |a3 + b3 cos q3|.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from itertools import combinations

import numpy as np
import pytest

from ua_env import Outcome, simulate
from ua_env.physics.controllers import actuated_torques_into, desired_motion_into
from ua_env.physics.dynamics import ArmDynamics
from ua_env.physics.integrator import action_mask, amplification, clearance_at, state_derivative
from ua_env.physics.model import compile_model, make_workspace, psc_subsets
from ua_env.scenarios.scenario import (
    Arm,
    Circle,
    Controller,
    Scenario,
    VirtualSpringDamper,
    load_scenario,
)

PAPER = load_scenario("paper")


def arm_scenario(passive, n, *, obstacles=None, name="test-arm"):
    """An n-link arm of 0.2 m links with the given passive joints, start 0, a bent goal."""
    length = 0.2
    arm = Arm(
        masses=(0.3,) * n,
        lengths=(length,) * n,
        com=(length / 2,) * n,
        passive=tuple(passive),
    )
    goal_q = tuple(0.6 - 0.1 * i for i in range(n))
    if obstacles is None:
        obstacles = (Circle(center=(0.3, -0.6), radius=0.05),)
    return Scenario(
        name=name,
        arm=arm,
        obstacles=tuple(obstacles),
        controller=Controller(kv=(2.0,) + (4.0,) * (n - 1), kp=(6.0,) + (10.0,) * (n - 1)),
        vsdm=VirtualSpringDamper(),
        start=(0.0,) * (2 * n),
        goal=goal_q + (0.0,) * n,
        weights=(1e4,) * n + (100.0,) * n,
    )


SCENARIOS = {
    "paper": PAPER,
    "passive-first": load_scenario("paper-passive-first"),
    "passive-middle": load_scenario("paper-passive-middle"),
    "four-link": load_scenario("four-link"),
    "five-link-(1,2)": arm_scenario((1, 2), 5),
    "five-link-(0,3)": arm_scenario((0, 3), 5),
}


# ---------------------------------------------------------------------------------------
# (a) numbering
# ---------------------------------------------------------------------------------------


def test_psc_subsets_numbering_and_counts():
    assert psc_subsets(3, 2) == [(0, 1), (0, 2), (1, 2)]
    assert psc_subsets(4, 2) == [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    for n in (4, 5):
        for m in range(1, n):
            subsets = psc_subsets(n, m)
            assert len(subsets) == math.comb(n, m)
            assert subsets == sorted(subsets)  # lexicographic
            assert len(set(subsets)) == len(subsets)
            assert all(len(s) == m and list(s) == sorted(s) for s in subsets)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_model_psc_tables(name):
    scenario = SCENARIOS[name]
    model = compile_model(scenario)
    n, active = scenario.n_joints, scenario.arm.active
    expected = list(combinations(range(n), len(active)))
    assert [tuple(row) for row in model.psc_controlled] == expected
    for controlled, free in zip(model.psc_controlled, model.psc_free, strict=True):
        assert sorted([*controlled, *free]) == list(range(n))
    assert tuple(model.passive) == scenario.arm.passive
    assert tuple(model.active) == active


# ---------------------------------------------------------------------------------------
# (b) the closed-loop accelerations
# ---------------------------------------------------------------------------------------


def circle_virtual_force(scenario: Scenario, q, qd) -> np.ndarray:
    """Q_v = sum over links in the zone of J_Q^T F n, eq. (15)-(16), circles only, static."""
    dyn = ArmDynamics(scenario.arm)
    joints = dyn.joint_positions(q)
    vsdm = scenario.vsdm
    force = np.zeros(scenario.n_joints)
    for obstacle in scenario.obstacles:
        assert isinstance(obstacle, Circle) and obstacle.motion.is_static
        c = np.asarray(obstacle.center)
        for i in range(scenario.n_joints):
            a, b = joints[i], joints[i + 1]
            s = float(np.clip((c - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0))
            point_q = a + s * (b - a)
            offset = point_q - c
            d = float(np.linalg.norm(offset)) - obstacle.radius
            if d >= vsdm.danger_distance:
                continue
            normal = offset / np.linalg.norm(offset)  # from P (on the circle) towards Q
            jac = dyn.point_jacobian(q, i, s * scenario.arm.lengths[i])
            de_dt = -((jac @ qd) @ normal)  # the obstacle is at rest
            magnitude = vsdm.stiffness * (vsdm.danger_distance - d) + vsdm.damping * de_dt
            force += jac.T @ (magnitude * normal)
    return force


def check_derivative(scenario, model, ws, x, psc, virtual_force):
    """Run state_derivative and check eq. (19) and the dynamics; False if inadmissible."""
    n = scenario.n_joints
    out = np.full(2 * n, np.nan)
    if not state_derivative(model, ws, 0.0, x, psc, virtual_force, out):
        return False
    q, qd = x[:n], x[n:]
    qdd = out[n:]
    np.testing.assert_array_equal(out[:n], qd)
    goal = np.asarray(scenario.goal)
    kv, kp = np.asarray(scenario.controller.kv), np.asarray(scenario.controller.kp)
    for i in model.psc_controlled[psc]:
        # eq. (19) with the set point: q_d = goal, qdot_d = goal rates, qddot_d = 0
        expected = kv[i] * (goal[n + i] - qd[i]) + kp[i] * (goal[i] - q[i])
        assert qdd[i] == pytest.approx(expected, rel=1e-14, abs=1e-14)
    dyn = ArmDynamics(scenario.arm)
    q_v = ws.force.copy()
    if not virtual_force:
        np.testing.assert_array_equal(q_v, 0.0)
    tau = dyn.mass_matrix(q) @ qdd + dyn.bias_forces(q, qd) - q_v
    np.testing.assert_allclose(tau[list(scenario.arm.passive)], 0.0, rtol=0, atol=1e-9)
    torques = np.zeros(model.m)
    actuated_torques_into(model, ws, torques)
    np.testing.assert_allclose(torques, tau[list(scenario.arm.active)], rtol=1e-9, atol=1e-12)
    return True


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_psc_accelerations_obey_law_and_dynamics(name):
    scenario = SCENARIOS[name]
    model = compile_model(scenario)
    ws = make_workspace(model)
    n = scenario.n_joints
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    admissible = np.zeros(model.psc_controlled.shape[0], dtype=int)
    for _ in range(60):
        x = np.concatenate([rng.uniform(-math.pi, math.pi, n), rng.uniform(-3.0, 3.0, n)])
        for psc in range(model.psc_controlled.shape[0]):
            admissible[psc] += check_derivative(scenario, model, ws, x, psc, False)
    # Each PSC is admissible at a good share of random states, so each was checked often.
    assert admissible.min() >= 8


def states_near_obstacle(scenario, count, rng):
    """Random states whose configuration lies in the dangerous zone (0 < d_m < d_r)."""
    model = compile_model(scenario)
    ws = make_workspace(model)
    n = scenario.n_joints
    found = []
    for _ in range(200_000):
        q = rng.uniform(-math.pi, math.pi, n)
        x = np.concatenate([q, rng.uniform(-2.0, 2.0, n)])
        if 0.0 < clearance_at(model, ws, 0.0, x) < scenario.vsdm.danger_distance:
            found.append(x)
            if len(found) == count:
                return found
    raise AssertionError("no state in the dangerous zone found")


@pytest.mark.parametrize("name", ["paper", "passive-first", "four-link"])
def test_psc_accelerations_with_virtual_force(name):
    scenario = SCENARIOS[name]
    model = compile_model(scenario)
    ws = make_workspace(model)
    n = scenario.n_joints
    rng = np.random.default_rng(7)
    checked = 0
    for x in states_near_obstacle(scenario, 30, rng):
        for psc in range(model.psc_controlled.shape[0]):
            if check_derivative(scenario, model, ws, x, psc, True):
                checked += 1
                # Q_v is J_Q^T F n of eq. (15)-(16), recomputed here for the circle.
                expected = circle_virtual_force(scenario, x[:n], x[n:])
                assert np.any(expected != 0.0)
                np.testing.assert_allclose(ws.force, expected, rtol=1e-9, atol=1e-13)
    assert checked >= 30


def test_virtual_force_pushes_arm_away():
    """At rest in the zone, moving q along Q_v increases the clearance (the physical sign)."""
    model = compile_model(PAPER)
    ws = make_workspace(model)
    rng = np.random.default_rng(11)
    for x in states_near_obstacle(PAPER, 20, rng):
        x[3:] = 0.0
        out = np.zeros(6)
        state_derivative(model, ws, 0.0, x, 0, True, out)
        q_v = ws.force.copy()
        assert np.linalg.norm(q_v) > 0.0
        before = clearance_at(model, ws, 0.0, x)
        moved = x.copy()
        moved[:3] += 1e-4 * q_v / np.linalg.norm(q_v)
        assert clearance_at(model, ws, 0.0, moved) > before


# ---------------------------------------------------------------------------------------
# (c) admissibility
# ---------------------------------------------------------------------------------------


def paper_a3_b3():
    m3, (_, l2, _), r3, i3 = (
        PAPER.arm.masses[2],
        PAPER.arm.lengths,
        PAPER.arm.com[2],
        PAPER.arm.inertias[2],
    )
    return m3 * r3**2 + i3, m3 * l2 * r3


def test_amplification_of_paper_psc1_matches_hand_formula():
    model = compile_model(PAPER)
    a3, b3 = paper_a3_b3()
    assert a3 / b3 == pytest.approx(2.0 / 3.0, rel=1e-12)
    rng = np.random.default_rng(1)
    for _ in range(200):
        state = np.concatenate([rng.uniform(-math.pi, math.pi, 3), rng.uniform(-2, 2, 3)])
        expected = a3 / abs(a3 + b3 * math.cos(state[2]))
        assert amplification(model, state, 1) == pytest.approx(expected, rel=1e-12)


def test_paper_psc1_inadmissible_near_its_singularity():
    model = compile_model(PAPER)
    limit = PAPER.controller.singularity_limit
    assert limit == 10.0
    # kappa = (2/3) / |2/3 + cos q3| crosses 10 at |2/3 + cos q3| = 1/15.
    for q12 in [(0.0, 0.0), (1.0, -0.5), (-2.0, 2.5)]:
        for offset, allowed in [
            (0.0, False),
            (0.03, False),
            (-0.06, False),
            (0.08, True),
            (-0.08, True),
        ]:
            q3 = math.acos(-2.0 / 3.0 + offset)
            mask = action_mask(model, [*q12, q3, 0.0, 0.0, 0.0])
            assert mask[1] == allowed, (q12, offset)
            assert mask[0]  # S = A is always admissible
    # Exactly singular is inadmissible, not NaN.
    q3 = math.acos(-2.0 / 3.0)
    assert amplification(model, [0.0, 0.0, q3, 0, 0, 0], 1) > 1e6
    assert not action_mask(model, [0.0, 0.0, q3, 0, 0, 0])[1]
    assert action_mask(model, np.zeros(6)).all()


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_psc_controlling_all_actuated_joints_has_unit_amplification(name):
    scenario = SCENARIOS[name]
    model = compile_model(scenario)
    psc = psc_subsets(scenario.n_joints, len(scenario.arm.active)).index(scenario.arm.active)
    rng = np.random.default_rng(3)
    for _ in range(100):
        state = np.concatenate(
            [rng.uniform(-math.pi, math.pi, scenario.n_joints), np.zeros(scenario.n_joints)]
        )
        assert amplification(model, state, psc) == pytest.approx(1.0, abs=1e-12)
        assert action_mask(model, state)[psc]


def test_state_derivative_refuses_inadmissible_psc():
    model = compile_model(PAPER)
    ws = make_workspace(model)
    x = np.array([0.0, 0.0, math.acos(-2.0 / 3.0) + 0.01, 0.0, 0.0, 0.0])
    out = np.zeros(6)
    assert not state_derivative(model, ws, 0.0, x, 1, True, out)
    assert state_derivative(model, ws, 0.0, x, 0, True, out)
    assert np.all(np.isfinite(out))


# ---------------------------------------------------------------------------------------
# (d) arms with passive joints in various places
# ---------------------------------------------------------------------------------------

ARMS = [
    (4, (1, 3)),
    (4, (0, 1)),
    (4, (2, 3)),
    (5, (0,)),
    (5, (2,)),
    (5, (4,)),
    (5, (1, 2)),
    (5, (0, 4)),
    (5, (1, 2, 3)),
]


@pytest.mark.parametrize(("n", "passive"), ARMS)
def test_multi_link_arms_simulate(n, passive):
    rng = np.random.default_rng(n * 100 + sum(passive))
    for obstacles in (None, ()):
        scenario = arm_scenario(passive, n, obstacles=obstacles)
        count = math.comb(n, n - len(passive))
        assert compile_model(scenario).psc_controlled.shape[0] == count
        seen = set()
        for trial in range(8):
            sequence = rng.integers(0, count, scenario.n_intervals)
            if trial == 0:  # the always-admissible PSC throughout
                sequence[:] = psc_subsets(n, n - len(passive)).index(scenario.arm.active)
            result = simulate(scenario, sequence)
            assert isinstance(result.outcome, Outcome)
            seen.add(result.outcome)
            assert np.all(np.isfinite(result.states))
            assert np.all(np.isfinite(result.torques))
            assert math.isfinite(result.energy) and math.isfinite(result.score)
            assert result.states.shape == (result.steps + 1, 2 * n)
            assert result.torques.shape == (result.steps, n - len(passive))
            if result.outcome is Outcome.COMPLETED:
                assert result.steps == scenario.n_steps
            else:
                assert result.steps < scenario.n_steps or result.outcome is Outcome.COLLISION
        assert seen  # at least one rollout ran


# ---------------------------------------------------------------------------------------
# (e) the desired motion
# ---------------------------------------------------------------------------------------


def quintic_scenario(duration):
    return dataclasses.replace(
        PAPER,
        controller=dataclasses.replace(
            PAPER.controller, nominal="quintic", nominal_duration=duration
        ),
        start=(0.2, -0.1, 0.3, 0.0, 0.0, 0.0),
    )


def desired(model, t):
    n = model.n
    q, qd, qdd = np.zeros(n), np.zeros(n), np.zeros(n)
    desired_motion_into(model, t, q, qd, qdd)
    return q, qd, qdd


@pytest.mark.parametrize("duration", [6.0, 0.0])
def test_quintic_nominal_matches_polynomial(duration):
    scenario = quintic_scenario(duration)
    model = compile_model(scenario)
    span = duration or scenario.horizon
    start = np.asarray(scenario.start[:3])
    delta = np.asarray(scenario.goal[:3]) - start
    for t in np.linspace(0.0, scenario.horizon, 101):
        q, qd, qdd = desired(model, t)
        tau = min(t / span, 1.0)
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / span
        dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / span**2
        np.testing.assert_allclose(q, start + delta * s, rtol=0, atol=1e-14)
        np.testing.assert_allclose(qd, delta * ds, rtol=0, atol=1e-14)
        np.testing.assert_allclose(qdd, delta * dds, rtol=0, atol=1e-13)
    # rest to rest: starts at the start, ends at the goal, at rest at both ends
    q0, qd0, _ = desired(model, 0.0)
    np.testing.assert_array_equal(q0, start)
    np.testing.assert_array_equal(qd0, 0.0)
    q1, qd1, qdd1 = desired(model, span)
    np.testing.assert_allclose(q1, scenario.goal[:3], atol=1e-15)
    np.testing.assert_array_equal(qd1, 0.0)
    np.testing.assert_array_equal(qdd1, 0.0)


def test_quintic_derivatives_match_finite_differences():
    model = compile_model(quintic_scenario(6.0))
    eps = 1e-6
    for t in np.linspace(0.05, 5.95, 40):
        q_minus, qd_minus, _ = desired(model, t - eps)
        q_plus, qd_plus, _ = desired(model, t + eps)
        _, qd, qdd = desired(model, t)
        np.testing.assert_allclose((q_plus - q_minus) / (2 * eps), qd, rtol=0, atol=1e-8)
        np.testing.assert_allclose((qd_plus - qd_minus) / (2 * eps), qdd, rtol=0, atol=1e-8)


def test_setpoint_nominal_is_the_goal():
    model = compile_model(PAPER)
    for t in (0.0, 3.3, 10.0):
        q, qd, qdd = desired(model, t)
        np.testing.assert_array_equal(q, PAPER.goal[:3])
        np.testing.assert_array_equal(qd, PAPER.goal[3:])
        np.testing.assert_array_equal(qdd, 0.0)


def test_quintic_controlled_coordinates_track_nominal():
    """Under the quintic nominal eq. (19) includes qddot_d and the reference rates."""
    scenario = quintic_scenario(6.0)
    model = compile_model(scenario)
    ws = make_workspace(model)
    x = np.array([0.1, 0.2, -0.3, 0.4, -0.5, 0.6])
    out = np.zeros(6)
    t = 2.0
    assert state_derivative(model, ws, t, x, 0, False, out)
    q_d, qd_d, qdd_d = desired(model, t)
    kv, kp = scenario.controller.kv, scenario.controller.kp
    for i in (0, 1):
        expected = qdd_d[i] + kv[i] * (qd_d[i] - x[3 + i]) + kp[i] * (q_d[i] - x[i])
        assert out[3 + i] == pytest.approx(expected, rel=1e-14)
