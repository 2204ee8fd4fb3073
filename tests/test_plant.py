"""The physical plant (docs/robustness.md) against independent truths, and the paper plant
against the numbers it gave before the physical plant existed.

* With the virtual force off and no model error the two plants describe the same motion
  (the controller's accelerations satisfy the passive rows, so the motors' torques move the
  true arm exactly as the controller planned); only the linear solve differs.
* The unactuated arm conserves its kinetic energy; friction dissipates it at the rate
  sum c_i qdot_i^2.
* A torque on one joint of the arm at rest gives q'' = M^-1 B tau with M worked out by hand.
* Motors saturate at their limits; noise is a function of its seed.
* ``tests/data/paper_plant_reference.npz`` holds results of the paper plant computed before
  this module existed; they must not move by a bit.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import ua_env
from ua_env.physics.dynamics import ArmDynamics
from ua_env.physics.model import Disturbances, compile_model, psc_subsets
from ua_env.physics.plant import integrate_plant, plant_acceleration, standard_normal
from ua_env.scenarios.scenario import Limits, ScenarioError

REFERENCE = Path(__file__).parent / "data" / "paper_plant_reference.npz"


def physical(scenario, **changes):
    scenario = ua_env.load_scenario(scenario)
    return dataclasses.replace(scenario, plant="physical", **changes)


def kinetic_energy(dynamics, states):
    n = dynamics.n
    return np.array([dynamics.kinetic_energy(x[:n], x[n:]) for x in states])


# --- the paper plant has not moved -------------------------------------------------------


@pytest.mark.parametrize("name", ua_env.builtin_scenarios())
@pytest.mark.parametrize("virtual_force", [True, False])
def test_paper_plant_matches_the_stored_reference(name, virtual_force):
    key = f"{name}/{virtual_force}"
    with np.load(REFERENCE) as data:
        ref = {f: data[f"{key}/{f}"] for f in (
            "seqs", "outcome", "energy", "score", "steps", "min_clearance", "final_state",
            "sim_states", "sim_torques", "adv_state", "adv_energy",
        )}  # fmt: skip
    scenario = ua_env.load_scenario(name)
    seqs = ref["seqs"].astype(np.int64)
    batch = ua_env.simulate_batch(scenario, seqs, virtual_force=virtual_force)
    for field in ("outcome", "energy", "steps", "min_clearance", "final_state"):
        np.testing.assert_array_equal(getattr(batch, field), ref[field], err_msg=field)
    # The stored scores predate goal reaching (docs/outcomes.md): with an infinite goal
    # tolerance, which counts every completed rollout as before, they agree to the bit; with
    # the default one they agree wherever the goal is reached or the rollout failed.
    lenient = dataclasses.replace(scenario, goal_tolerance=math.inf)
    np.testing.assert_array_equal(
        ua_env.simulate_batch(lenient, seqs, virtual_force=virtual_force).score, ref["score"]
    )
    same = batch.reached_goal | ~batch.completed
    np.testing.assert_array_equal(batch.score[same], ref["score"][same])
    assert np.all(batch.score[~same] > ref["score"][~same])
    run = ua_env.simulate(scenario, seqs[1], virtual_force=virtual_force)
    np.testing.assert_array_equal(run.states[::25], ref["sim_states"])
    np.testing.assert_array_equal(run.torques[::25], ref["sim_torques"])
    starts = np.repeat([scenario.start], 8, axis=0)
    step = ua_env.advance_states(scenario, starts, 3, seqs[:8, 3], virtual_force=virtual_force)
    np.testing.assert_array_equal(step.state, ref["adv_state"])
    np.testing.assert_array_equal(step.energy, ref["adv_energy"])


# --- the physical plant without model error is the paper model without virtual force -----


@pytest.mark.parametrize("name", ua_env.builtin_scenarios())
def test_physical_plant_without_virtual_force_equals_the_paper_model(name):
    paper = ua_env.load_scenario(name)
    plant = physical(paper)
    controllers = len(psc_subsets(paper.n_joints, len(paper.arm.active)))
    rng = np.random.default_rng(5)
    sequences = [np.zeros(paper.n_intervals, dtype=np.int64)]
    sequences += [rng.integers(0, controllers, paper.n_intervals) for _ in range(5)]
    compared = 0
    for sequence in sequences:
        a = ua_env.simulate(paper, sequence, virtual_force=False)
        b = ua_env.simulate(plant, sequence, virtual_force=False)
        assert a.outcome == b.outcome and a.steps == b.steps
        np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-9)
        assert abs(b.energy - a.energy) <= 1e-9 * a.energy
        # The motors deliver tau_A = (M q'' + h)_A, the paper's actuated torques.
        np.testing.assert_allclose(b.torques, a.torques, rtol=0, atol=1e-9)
        compared += a.steps
    assert compared >= 5 * paper.steps_per_interval  # not only rollouts that fail at once


def test_physical_plant_with_virtual_force_moves_differently():
    """The passive row's share of Q_v has no motor: with the force on, the plants differ
    (the certified optimum grazes the obstacle, deep inside the dangerous zone)."""
    sequence = [int(c) for c in "22212022101020120121"]
    paper = ua_env.simulate("paper", sequence)
    plant = ua_env.simulate(physical("paper"), sequence)
    assert paper.completed and plant.outcome is ua_env.Outcome.COLLISION
    assert np.max(np.abs(plant.states - paper.states[: plant.steps + 1])) > 1e-6


# --- the true arm alone -------------------------------------------------------------------


@pytest.mark.parametrize("name", ["paper", "four-link"])
def test_unactuated_arm_conserves_kinetic_energy(name):
    scenario = physical(name)
    model = compile_model(scenario)
    rng = np.random.default_rng(11)
    x0 = np.concatenate([rng.uniform(-1.5, 1.5, model.n), rng.normal(0.0, 2.0, model.n)])
    states = integrate_plant(model, x0, np.zeros((200, model.m)))  # 2 s, no torque
    energy = kinetic_energy(ArmDynamics(scenario.arm), states)
    assert np.max(np.abs(states[-1] - x0)) > 0.1  # the arm did move
    assert np.max(np.abs(energy / energy[0] - 1.0)) < 1e-6


def test_friction_dissipates_energy_at_the_rate_it_should():
    friction = (0.01, 0.02, 0.005)
    scenario = physical("paper")
    model = compile_model(scenario, disturbances=Disturbances(friction=friction))
    x0 = np.array([0.3, -0.8, 1.2, 2.0, -1.0, 3.0])
    states = integrate_plant(model, x0, np.zeros((300, model.m)))
    dynamics = ArmDynamics(scenario.arm)
    energy = kinetic_energy(dynamics, states)
    assert np.all(np.diff(energy) < 0.0)
    assert energy[-1] < 0.9 * energy[0]
    # dE/dt = -sum c_i qdot_i^2, checked by the trapezoid rule over the run.
    power = -(np.asarray(friction) * states[:, 3:] ** 2).sum(axis=1)
    lost = np.trapezoid(power, dx=model.time_step)
    assert abs((energy[-1] - energy[0]) - lost) < 1e-4 * abs(lost)


def test_one_torque_on_the_straight_arm_at_rest():
    """The paper arm straight (q = 0) at rest: h = 0, so q'' = M^-1 B tau, with M worked out
    by hand. Link i (0-based) has its centre of mass at i l + r from the base; joint j sits
    at j l; so M_jk = sum over links i >= max(j, k) of m (d_ij d_ik) + I, d_ij = (i - j) l + r,
    with m = 0.3, l = 0.3, r = 0.15, I = m l^2 / 12 = 0.00225."""
    m, inertia = 0.3, 0.00225
    mass = np.array(
        [
            [m * (0.15**2 + 0.45**2 + 0.75**2) + 3 * inertia, m * (0.45 * 0.15 + 0.75 * 0.45)
             + 2 * inertia, m * 0.75 * 0.15 + inertia],
            [0.0, m * (0.15**2 + 0.45**2) + 2 * inertia, m * 0.45 * 0.15 + inertia],
            [0.0, 0.0, m * 0.15**2 + inertia],
        ]
    )  # fmt: skip
    mass = np.triu(mass) + np.triu(mass, 1).T
    np.testing.assert_allclose(mass[0], [0.243, 0.126, 0.036], rtol=1e-12)  # the hand numbers
    model = compile_model(physical("paper"))
    assert list(model.active) == [0, 1]
    for motor, joint in ((0, 0), (1, 1)):
        torque = np.zeros(2)
        torque[motor] = 0.05
        generalized = np.zeros(3)
        generalized[joint] = 0.05
        expected = np.linalg.solve(mass, generalized)
        np.testing.assert_allclose(
            plant_acceleration(model, np.zeros(6), torque), expected, rtol=1e-12, atol=1e-15
        )


def test_torques_saturate_at_the_motor_limits():
    limits = (0.02, 0.01)
    scenario = physical("paper", limits=Limits(torque=limits))
    model = compile_model(scenario)
    rng = np.random.default_rng(2)
    torques = rng.normal(0.0, 0.05, (100, 2))
    clipped = np.clip(torques, -np.asarray(limits), np.asarray(limits))
    x0 = np.zeros(6)
    np.testing.assert_array_equal(
        integrate_plant(model, x0, torques), integrate_plant(model, x0, clipped)
    )
    free = compile_model(physical("paper"))
    assert not np.array_equal(
        integrate_plant(free, x0, torques), integrate_plant(model, x0, torques)
    )
    # In closed loop: the delivered torques never exceed the limits, and they reach them.
    run = ua_env.simulate(scenario, [2] * 20)
    delivered = np.abs(run.torques)
    assert np.all(delivered <= np.asarray(limits))
    assert np.any(delivered == np.asarray(limits))
    assert not np.array_equal(
        run.states[:50], ua_env.simulate(physical("paper"), [2] * 20).states[:50]
    )


# --- noise --------------------------------------------------------------------------------


def test_standard_normal_draws_are_standard_normal():
    draws = np.array([standard_normal(3, step, ch) for step in range(4000) for ch in range(5)])
    assert abs(draws.mean()) < 0.03 and abs(draws.std() - 1.0) < 0.03
    assert abs(np.mean(draws**4) - 3.0) < 0.2  # the kurtosis of a normal
    assert standard_normal(3, 10, 1) == standard_normal(3, 10, 1)
    assert standard_normal(3, 10, 1) != standard_normal(4, 10, 1)


def noisy(seed, **levels):
    return compile_model(physical("paper"), disturbances=Disturbances(seed=seed, **levels))


def test_noise_is_a_function_of_the_seed():
    levels = {"q_noise": 1e-3, "qd_noise": 1e-2, "torque_noise": 1e-3}
    sequences = np.array([[2] * 20, [0, 2] * 10])
    first = ua_env.simulate_batch(noisy(7, **levels), sequences)
    again = ua_env.simulate_batch(noisy(7, **levels), sequences)
    other = ua_env.simulate_batch(noisy(8, **levels), sequences)
    np.testing.assert_array_equal(first.final_state, again.final_state)
    assert not np.array_equal(first.final_state, other.final_state)
    quiet = ua_env.simulate_batch(physical("paper"), sequences)
    assert not np.array_equal(first.final_state, quiet.final_state)


def test_zero_noise_equals_no_noise_bit_for_bit():
    sequences = np.array([[2] * 20, [1, 2, 0, 2] * 5])
    zero = ua_env.simulate_batch(noisy(12345), sequences, trajectories=True)
    none = ua_env.simulate_batch(physical("paper"), sequences, trajectories=True)
    np.testing.assert_array_equal(zero.trajectories, none.trajectories)
    np.testing.assert_array_equal(zero.energy, none.energy)


def test_noise_does_not_depend_on_batch_order():
    levels = {"q_noise": 2e-3, "qd_noise": 2e-2}
    models = [noisy(seed, **levels) for seed in range(6)]
    sequences = np.tile([2] * 20, (6, 1))
    forward = ua_env.simulate_batch(models, sequences)
    backward = ua_env.simulate_batch(models[::-1], sequences)
    np.testing.assert_array_equal(forward.final_state, backward.final_state[::-1])
    assert len({tuple(row) for row in forward.final_state}) == 6


# --- the scenario keys --------------------------------------------------------------------


def test_plant_and_torque_limits_round_trip_through_toml(tmp_path):
    scenario = physical("paper", limits=Limits(torque=(0.5, 0.25)))
    path = ua_env.save_scenario(scenario, tmp_path / "physical.toml")
    text = path.read_text()
    assert 'plant = "physical"' in text and "torque = [" in text
    assert ua_env.load_scenario(path) == scenario
    assert ua_env.load_scenario("paper").plant == "paper"
    paper_text = ua_env.save_scenario(ua_env.load_scenario("paper"), tmp_path / "p.toml")
    assert "torque" not in paper_text.read_text()


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"plant": "real"}, "plant must be 'paper' or 'physical'"),
        ({"limits": Limits(torque=(1.0, 1.0))}, "limits.torque needs plant = 'physical'"),
        ({"plant": "physical", "limits": Limits(torque=(1.0,))}, "one limit per actuated joint"),
    ],
)
def test_bad_plant_settings_name_the_field(changes, message):
    with pytest.raises(ScenarioError, match=message):
        dataclasses.replace(ua_env.load_scenario("paper"), **changes)


@pytest.mark.parametrize("torque", [[0.0, 1.0], [-1.0, 1.0], [float("nan"), 1.0]])
def test_bad_torque_limits_name_the_entry(torque):
    with pytest.raises(ScenarioError, match=r"limits.torque"):
        Limits(torque=torque)


def test_bad_disturbances_name_the_field():
    with pytest.raises(ValueError, match="disturbances.q_noise"):
        Disturbances(q_noise=-1.0)
    with pytest.raises(ValueError, match=r"disturbances.friction\[1\]"):
        Disturbances(friction=(0.0, float("inf"), 0.0))
    with pytest.raises(ValueError, match="disturbances.friction has 2 entries"):
        compile_model(physical("paper"), disturbances=Disturbances(friction=(0.1, 0.1)))
    with pytest.raises(ValueError, match="the paper plant has no separate true arm"):
        compile_model(ua_env.load_scenario("paper"), disturbances=Disturbances(q_noise=1e-3))
