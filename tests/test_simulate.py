"""``simulate``: result fields, sequence validation, the virtual force, and a reference run.

The reference is a plain-numpy re-implementation of the closed loop of docs/physics.md
(PSC law, passive rows, VSDM on circles, classic RK4, cost of eq. 21, outcome checks),
played against ``simulate`` step for step.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from ua_env import Circle, Outcome, SimulationResult, builtin_scenarios, load_scenario, simulate
from ua_env.physics.dynamics import ArmDynamics
from ua_env.physics.model import psc_subsets
from ua_env.rollouts.simulate import validate_sequence

PAPER = load_scenario("paper")
COMPLETES = [2] * 20  # completes in the paper scenario, passing through the dangerous zone


def step_cost_bound(scenario):
    n = scenario.n_joints
    w = np.asarray(scenario.weights)
    lim = scenario.limits
    return w[:n].sum() * lim.max_angle_error**2 + w[n:].sum() * lim.max_speed**2


def documented_score(scenario, energy, outcome, steps, final_error):
    """The score of ua_env.physics.outcome's docstring, from the scenario's numbers."""
    n_steps, bound, tolerance = scenario.n_steps, step_cost_bound(scenario), scenario.goal_tolerance
    if outcome is Outcome.COMPLETED:
        if final_error <= tolerance:
            return energy
        return n_steps * bound + bound * (1 - tolerance / final_error)
    return (2 * n_steps - steps + 1) * bound + energy / max(steps, 1)


def circle_clearance(scenario, q):
    """min over links and circles of the signed distance (segments have radius 0)."""
    joints = ArmDynamics(scenario.arm).joint_positions(q)
    best = math.inf
    for obstacle in scenario.obstacles:
        c = np.asarray(obstacle.center)
        for a, b in zip(joints[:-1], joints[1:], strict=True):
            s = float(np.clip((c - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0))
            best = min(best, float(np.linalg.norm(a + s * (b - a) - c)) - obstacle.radius)
    return best


# ---------------------------------------------------------------------------------------
# Result fields
# ---------------------------------------------------------------------------------------


def check_fields(result: SimulationResult, scenario, sequence, virtual_force=True):
    n, m = scenario.n_joints, len(scenario.arm.active)
    k = result.steps
    assert isinstance(result.outcome, Outcome)
    assert result.scenario == scenario
    assert result.virtual_force is virtual_force
    assert result.sequence.dtype == np.int64
    np.testing.assert_array_equal(result.sequence, sequence)
    assert isinstance(result.steps, int) and 0 <= k <= scenario.n_steps
    assert result.times.shape == (k + 1,)
    np.testing.assert_allclose(result.times, np.arange(k + 1) * scenario.time_step)
    assert result.states.shape == (k + 1, 2 * n)
    np.testing.assert_array_equal(result.states[0], scenario.start)
    assert result.clearances.shape == (k + 1,)
    assert result.torques.shape == (k, m)
    np.testing.assert_array_equal(
        result.controllers, np.repeat(sequence, scenario.steps_per_interval)[:k]
    )
    np.testing.assert_array_equal(result.final_state, result.states[-1])
    np.testing.assert_array_equal(result.final_angles, result.states[-1, :n])
    assert result.max_angle_error == pytest.approx(
        np.abs(result.states[-1, :n] - np.asarray(scenario.goal[:n])).max()
    )
    assert result.completed == (result.outcome is Outcome.COMPLETED)
    for array in (result.states, result.clearances, result.torques):
        assert np.all(np.isfinite(array))
    # eq. (21) recomputed from the trajectory (set-point nominal: x_d is the goal)
    if scenario.controller.nominal == "setpoint":
        error = result.states[1:] - np.asarray(scenario.goal)
        energy = float(np.einsum("ki,i,ki->", error, np.asarray(scenario.weights), error))
        assert result.energy == pytest.approx(energy, rel=1e-12)
    final_error = float(np.abs(result.states[-1, :n] - np.asarray(scenario.goal[:n])).max())
    assert result.score == pytest.approx(
        documented_score(scenario, result.energy, result.outcome, k, final_error), rel=1e-12
    )
    assert result.reached_goal == (result.completed and final_error <= scenario.goal_tolerance)
    if scenario.obstacles:
        assert result.min_clearance == pytest.approx(result.clearances.min(), rel=1e-12)
    else:
        assert result.min_clearance == math.inf
    if result.outcome is Outcome.COMPLETED:
        assert k == scenario.n_steps
        assert result.clearances.min() > 0.0
    elif result.outcome is Outcome.COLLISION:
        assert result.clearances[-1] <= 0.0 and result.clearances[:-1].min() > 0.0
    else:
        assert k < scenario.n_steps
    summary = result.summary()
    assert result.outcome.label in summary and scenario.name in summary


def test_completed_result_fields():
    result = simulate("paper", COMPLETES)
    assert result.outcome is Outcome.COMPLETED and result.steps == 1000
    # It completes 0.48 rad from the goal: no success, scored in the band of misses.
    assert not result.reached_goal and result.score > result.energy
    check_fields(result, PAPER, COMPLETES)
    # clearances against a hand computation for the circle
    for k in (0, 100, 500, 1000):
        assert result.clearances[k] == pytest.approx(
            circle_clearance(PAPER, result.states[k, :3]), abs=1e-12
        )


def test_failed_result_fields():
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(60):
        sequence = rng.integers(0, 3, 20)
        result = simulate(PAPER, sequence)
        check_fields(result, PAPER, sequence)
        seen.add(result.outcome)
    assert {Outcome.COLLISION, Outcome.SINGULAR, Outcome.DIVERGED} <= seen


@pytest.mark.parametrize("name", builtin_scenarios())
def test_results_never_nan(name):
    scenario = load_scenario(name)
    n_psc = math.comb(scenario.n_joints, len(scenario.arm.active))
    rng = np.random.default_rng(1)
    for virtual_force in (True, False):
        for _ in range(10):
            sequence = rng.integers(0, n_psc, scenario.n_intervals)
            result = simulate(name, sequence, virtual_force=virtual_force)
            check_fields(result, scenario, sequence, virtual_force)
            assert math.isfinite(result.energy) and math.isfinite(result.score)


def test_accepts_name_path_and_scenario(tmp_path):
    from ua_env import save_scenario

    path = save_scenario(PAPER, tmp_path / "p.toml")
    a = simulate("paper", COMPLETES)
    b = simulate(PAPER, COMPLETES)
    c = simulate(path, COMPLETES)
    for other in (b, c):
        np.testing.assert_array_equal(a.states, other.states)
        assert a.score == other.score


# ---------------------------------------------------------------------------------------
# Sequence validation
# ---------------------------------------------------------------------------------------


def test_validate_sequence():
    out = validate_sequence([0, 1, 2], 3, 3)
    assert out.dtype == np.int64 and out.tolist() == [0, 1, 2]
    # One contract for every PSC index (ua_env.io.pscs): whole-number floats are refused.
    with pytest.raises(TypeError, match="dtype float64"):
        validate_sequence(np.array([2.0, 0.0]), 2, 3)
    assert validate_sequence(np.array([1, 2], dtype=np.uint8), 2, 3).tolist() == [1, 2]
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        validate_sequence([0, 1], 3, 3)
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        validate_sequence([[0, 1, 2]], 3, 3)
    with pytest.raises(ValueError, match=r"sequence\[1\] = 3"):
        validate_sequence([0, 3, 1], 3, 3)
    with pytest.raises(ValueError, match=r"sequence\[2\] = -1"):
        validate_sequence([0, 1, -1], 3, 3)
    with pytest.raises(TypeError, match="integer"):
        validate_sequence([0.0, 1.5, 2.0], 3, 3)
    with pytest.raises(TypeError, match="integer"):
        validate_sequence([0.0, math.nan, 2.0], 3, 3)
    with pytest.raises(TypeError, match="bool"):
        validate_sequence([True, False, True], 3, 3)
    with pytest.raises(TypeError):
        validate_sequence(["0", "1", "2"], 3, 3)


def test_simulate_validates_its_sequence():
    with pytest.raises(ValueError):
        simulate("paper", [2] * 19)
    with pytest.raises(ValueError):
        simulate("paper", [2] * 19 + [3])
    with pytest.raises(TypeError):
        simulate("paper", [2.5] * 20)
    with pytest.raises(TypeError):
        simulate("paper", [True] * 20)
    # whole-number floats are refused too (one contract, ua_env.io.pscs), naming the dtype
    with pytest.raises(TypeError, match="dtype float64"):
        simulate("paper", [2.0] * 20)
    # numpy integers of any width are accepted and mean the same
    np.testing.assert_array_equal(
        simulate("paper", np.array(COMPLETES, dtype=np.uint8)).states,
        simulate("paper", COMPLETES).states,
    )


# ---------------------------------------------------------------------------------------
# The virtual force
# ---------------------------------------------------------------------------------------


def test_virtual_force_changes_motion_in_dangerous_zone():
    on = simulate("paper", COMPLETES)
    off = simulate("paper", COMPLETES, virtual_force=False)
    assert on.min_clearance < PAPER.vsdm.danger_distance
    assert off.virtual_force is False
    # identical until the arm first enters the zone, different afterwards
    first = int(np.argmax(on.clearances < PAPER.vsdm.danger_distance))
    assert first > 0
    np.testing.assert_array_equal(on.states[:first], off.states[:first])
    steps = min(on.steps, off.steps)
    assert np.abs(on.states[:steps] - off.states[:steps]).max() > 1e-6
    assert on.energy != off.energy


def test_virtual_force_irrelevant_outside_dangerous_zone():
    far = dataclasses.replace(PAPER, obstacles=(Circle(center=(-0.9, -0.9), radius=0.05),))
    on = simulate(far, COMPLETES)
    off = simulate(far, COMPLETES, virtual_force=False)
    assert on.min_clearance > far.vsdm.danger_distance
    np.testing.assert_array_equal(on.states, off.states)
    assert on.energy == off.energy


def test_no_obstacle_result():
    empty = dataclasses.replace(PAPER, obstacles=())
    result = simulate(empty, COMPLETES)
    check_fields(result, empty, COMPLETES)
    assert result.min_clearance == math.inf
    data = result.to_dict()
    assert data["min_clearance"] is None
    json.dumps(data, allow_nan=False)


# ---------------------------------------------------------------------------------------
# to_dict
# ---------------------------------------------------------------------------------------


def test_to_dict_is_json():
    rng = np.random.default_rng(2)
    for sequence in [COMPLETES] + [rng.integers(0, 3, 20) for _ in range(10)]:
        result = simulate("paper", sequence)
        data = result.to_dict()
        text = json.dumps(data, allow_nan=False)
        back = json.loads(text)
        assert back == data
        assert back["outcome"] == result.outcome.label
        assert back["sequence"] == [int(c) for c in sequence]
        assert back["steps"] == result.steps
        assert back["energy"] == result.energy and back["score"] == result.score
        assert back["final_state"] == result.final_state.tolist()
        assert back["scenario"] == "paper"
        assert back["virtual_force"] is True
        assert back["min_clearance"] == result.min_clearance


# ---------------------------------------------------------------------------------------
# An independent reference implementation of the closed loop
# ---------------------------------------------------------------------------------------


def nearest_passive(link, passive):
    return min(passive, key=lambda j: (abs(j - link), j > link))


def circle_at(obstacle, t):
    """Centre and velocity of a circle at time t (its motion written out here)."""
    mo = obstacle.motion
    c = np.asarray(obstacle.center, dtype=float)
    if mo.kind == "linear":
        return c + np.asarray(mo.velocity) * t, np.asarray(mo.velocity, dtype=float)
    if mo.kind == "periodic":
        w = 2 * math.pi * mo.frequency
        amp = np.asarray(mo.amplitude)
        return c + amp * math.sin(w * t + mo.phase), amp * w * math.cos(w * t + mo.phase)
    return c, np.zeros(2)


def reference_force(scenario, dyn, t, q, qd):
    """Q_v of eq. (15)-(16) for circles: J_Q^T F n, or eq. (18) literally."""
    joints = dyn.joint_positions(q)
    vsdm = scenario.vsdm
    force = np.zeros(scenario.n_joints)
    for obstacle in scenario.obstacles:
        assert isinstance(obstacle, Circle)
        c, v_obstacle = circle_at(obstacle, t)
        for i in range(scenario.n_joints):
            a, b = joints[i], joints[i + 1]
            s = float(np.clip((c - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0))
            point = a + s * (b - a)
            dist = float(np.linalg.norm(point - c))
            d = dist - obstacle.radius
            if d >= vsdm.danger_distance:
                continue
            normal = (point - c) / dist
            jac = dyn.point_jacobian(q, i, s * scenario.arm.lengths[i])
            de_dt = -((jac @ qd - v_obstacle) @ normal)
            f = (vsdm.stiffness * (vsdm.danger_distance - d) + vsdm.damping * de_dt) * normal
            if vsdm.model == "jacobian":
                force += jac.T @ f
            else:
                k = nearest_passive(i, scenario.arm.passive)
                lever = point - joints[k]
                force[k] += lever[0] * f[1] - lever[1] * f[0]
    return force


def reference_clearance(scenario, t, q):
    joints = ArmDynamics(scenario.arm).joint_positions(q)
    best = math.inf
    for obstacle in scenario.obstacles:
        c, _ = circle_at(obstacle, t)
        for a, b in zip(joints[:-1], joints[1:], strict=True):
            s = float(np.clip((c - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0))
            best = min(best, float(np.linalg.norm(a + s * (b - a) - c)) - obstacle.radius)
    return best


def reference_desired(scenario, t):
    """x_d(t) and qddot_d(t): the goal, or the quintic from start to goal (then held)."""
    n = scenario.n_joints
    goal = np.asarray(scenario.goal, dtype=float)
    controller = scenario.controller
    if controller.nominal == "setpoint":
        return goal[:n], goal[n:], np.zeros(n)
    span = controller.nominal_duration or scenario.horizon
    tau = min(t / span, 1.0)
    start = np.asarray(scenario.start[:n])
    delta = goal[:n] - start
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    ds = 30 * tau**2 * (1 - tau) ** 2 / span
    dds = 60 * tau * (1 - tau) * (1 - 2 * tau) / span**2
    return start + delta * s, delta * ds, delta * dds


def reference_rollout(scenario, sequence, virtual_force=True):
    n = scenario.n_joints
    dyn = ArmDynamics(scenario.arm)
    passive = list(scenario.arm.passive)
    subsets = psc_subsets(n, n - len(passive))
    kv, kp = np.asarray(scenario.controller.kv), np.asarray(scenario.controller.kp)
    w = np.asarray(scenario.weights)
    lim = scenario.limits

    def deriv(t, x, psc):
        q, qd = x[:n], x[n:]
        controlled = list(subsets[psc])
        free = [i for i in range(n) if i not in controlled]
        mass = dyn.mass_matrix(q)
        bias = dyn.bias_forces(q, qd)
        qv = reference_force(scenario, dyn, t, q, qd) if virtual_force else np.zeros(n)
        q_d, qd_d, qdd_d = reference_desired(scenario, t)
        qdd = qdd_d + kv * (qd_d - qd) + kp * (q_d - q)  # eq. (19), kept for S only
        m_pf = mass[np.ix_(passive, free)]
        kappa = np.abs(np.linalg.solve(m_pf, mass[np.ix_(passive, passive)])).sum(axis=1).max()
        if not kappa <= scenario.controller.singularity_limit:
            return None
        rhs = qv[passive] - bias[passive] - mass[np.ix_(passive, controlled)] @ qdd[controlled]
        qdd[free] = np.linalg.solve(m_pf, rhs)
        return np.concatenate([qd, qdd])

    x = np.asarray(scenario.start, dtype=float)
    states, energy, h = [x], 0.0, scenario.time_step
    for k in range(scenario.n_steps):
        psc = sequence[k // scenario.steps_per_interval]
        t = k * h
        k1 = deriv(t, x, psc)
        k2 = None if k1 is None else deriv(t + 0.5 * h, x + 0.5 * h * k1, psc)
        k3 = None if k2 is None else deriv(t + 0.5 * h, x + 0.5 * h * k2, psc)
        k4 = None if k3 is None else deriv(t + h, x + h * k3, psc)
        if k4 is None:
            return Outcome.SINGULAR, np.array(states), energy
        xn = x + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
        q_d, qd_d, _ = reference_desired(scenario, (k + 1) * h)
        e = xn - np.concatenate([q_d, qd_d])
        if not (
            np.all(np.abs(e[:n]) <= lim.max_angle_error) and np.all(np.abs(e[n:]) <= lim.max_speed)
        ):
            return Outcome.DIVERGED, np.array(states), energy
        x = xn
        states.append(x)
        energy += float(e @ (w * e))
        if scenario.obstacles and reference_clearance(scenario, (k + 1) * h, x[:n]) <= 0.0:
            return Outcome.COLLISION, np.array(states), energy
    return Outcome.COMPLETED, np.array(states), energy


# enters the dangerous zone with links whose force the two models route differently
FOUR_LINK_SEQUENCE = [1, 3, 2, 4, 3, 4, 2, 4, 5, 2, 0, 1, 4, 1, 2, 0, 4, 4, 1, 2]

REFERENCE_CASES = [
    ("four-link", FOUR_LINK_SEQUENCE, True, "jacobian"),
    ("four-link", FOUR_LINK_SEQUENCE, True, "paper"),
    ("paper", COMPLETES, True, "jacobian"),
    ("paper", COMPLETES, False, "jacobian"),
    ("paper", COMPLETES, True, "paper"),
    ("paper", [0] * 20, True, "jacobian"),  # diverges
    # a moving obstacle: its position and velocity at every RK4 stage time
    (
        "moving-obstacle",
        [2, 2, 2, 0, 0, 1, 1, 1, 2, 0, 1, 0, 0, 2, 0, 0, 0, 0, 0, 2],
        True,
        "jacobian",
    ),
    ("paper-passive-first", None, True, "jacobian"),
    ("four-link", None, True, "jacobian"),
]


@pytest.mark.parametrize(("name", "sequence", "virtual_force", "force_model"), REFERENCE_CASES)
def test_simulate_matches_reference_implementation(name, sequence, virtual_force, force_model):
    scenario = load_scenario(name)
    scenario = dataclasses.replace(
        scenario, vsdm=dataclasses.replace(scenario.vsdm, model=force_model)
    )
    if sequence is None:  # the first random sequence that stays admissible for a while
        rng = np.random.default_rng(3)
        n_psc = math.comb(scenario.n_joints, len(scenario.arm.active))
        for _ in range(100):
            sequence = rng.integers(0, n_psc, scenario.n_intervals)
            if simulate(scenario, sequence).steps >= 300:
                break
    result = simulate(scenario, sequence, virtual_force=virtual_force)
    outcome, states, energy = reference_rollout(scenario, np.asarray(sequence), virtual_force)
    assert result.outcome is outcome
    assert result.steps == len(states) - 1
    np.testing.assert_allclose(result.states, states, rtol=0, atol=1e-9)
    assert result.energy == pytest.approx(energy, rel=1e-9)


@pytest.mark.parametrize(
    "sequence",
    [[2] * 20, [0, 1, 0, 0, 1, 1, 1, 0, 2, 2, 1, 2, 1, 2, 0, 1, 1, 0, 1, 2]],
)
def test_simulate_matches_reference_with_quintic_nominal(sequence):
    scenario = dataclasses.replace(
        PAPER,
        controller=dataclasses.replace(PAPER.controller, nominal="quintic", nominal_duration=6.0),
    )
    result = simulate(scenario, sequence)
    check_fields(result, scenario, sequence)
    outcome, states, energy = reference_rollout(scenario, np.asarray(sequence))
    assert result.outcome is outcome
    np.testing.assert_allclose(result.states, states, rtol=0, atol=1e-9)
    assert result.energy == pytest.approx(energy, rel=1e-9)


def test_force_models_differ_where_it_matters():
    """The case above is a real test of eq. (18): the two force models move the arm apart."""
    four = load_scenario("four-link")
    literal = dataclasses.replace(four, vsdm=dataclasses.replace(four.vsdm, model="paper"))
    a, b = simulate(four, FOUR_LINK_SEQUENCE), simulate(literal, FOUR_LINK_SEQUENCE)
    steps = min(a.steps, b.steps)
    assert steps > 300
    assert np.abs(a.states[:steps] - b.states[:steps]).max() > 1e-2
