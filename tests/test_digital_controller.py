"""The digital controller on the physical plant (docs/robustness.md, "The digital controller").

Independent truths, none taken from the plant kernels:

* a plain-numpy loop written from the docs' equations: the paper's closed-form M and h
  (``tests/test_dynamics.py``), the PSC law of eq. (19) with the passive rows, the delayed
  measurement, the motors' response, saturation, noise, Coulomb friction and torque pulses,
  classic RK4 with the torques held, and the counter-based noise re-implemented here
  (splitmix64 and Box-Muller on Python integers). It must follow the engine step by step;
* the physical plant of today: with the defaults (and with every effect switched off by a
  zero) the engines give ``==`` results, and ``tests/data/physical_plant_reference.npz``
  holds the physical plant's results computed before the digital controller existed
  (commit f3d1528, by :func:`physical_results` below), which must not move by a bit;
* every engine (``simulate``, ``simulate_batch``, the PSC env, its vector env, the torque
  engines) plays the same plan to the same bits.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from test_dynamics import paper_closed_form

import ua_env
from ua_env.physics.integrator import rollout
from ua_env.physics.model import compile_model, make_workspace, psc_subsets
from ua_env.scenarios.plant import Disturbances
from ua_env.scenarios.scenario import ScenarioError
from ua_env.scenarios.uncertainty import Uncertainty

REFERENCE = Path(__file__).parent / "data" / "physical_plant_reference.npz"
#: The robust receding plan of docs/robustness.md.
ROBUST_PLAN = [int(c) for c in "22221202211112112112"]
PLANS = np.array([ROBUST_PLAN, [2] * 20, [0, 1, 2] * 6 + [0, 1]])
NOISY = {"masses": 0.05, "lengths": 0.05, "q_noise": 1e-3, "torque_noise": 0.01,
         "friction": [0.0, 0.02]}  # fmt: skip
DIGITAL = Disturbances(
    sample_hold=True, delay=0.03, torque_response=0.6, coulomb=(0.02, 0.01, 0.005),
    pulse_count=3, pulse_amplitude=0.05, pulse_width=0.1, q_noise=1e-3, qd_noise=1e-2,
    torque_noise=5e-3, friction=(1e-3, 1e-3, 1e-3), seed=11,
)  # fmt: skip


def physical(uncertainty=None, **changes):
    """The paper scenario on the physical plant, with ``changes`` and an ``[uncertainty]``
    table."""
    scenario = dataclasses.replace(ua_env.load_scenario("paper"), plant="physical", **changes)
    return scenario.with_plant(uncertainty=uncertainty)


def physical_results(scenario) -> dict[str, np.ndarray]:
    """The results the reference file holds, computed now."""
    out = {}
    for i, plan in enumerate(PLANS):
        r = ua_env.simulate(scenario, plan)
        out[f"sim{i}_states"] = r.states
        out[f"sim{i}_torques"] = r.torques
        out[f"sim{i}_energy"] = np.array(r.energy)
    models = ua_env.sample_models(scenario, 6, seed=7, uncertainty=NOISY)
    batch = ua_env.simulate_batch(models, PLANS[:1], trajectories=True)
    out["batch_traj"] = batch.trajectories
    out["batch_energy"] = batch.energy
    out["batch_outcome"] = batch.outcome
    return out


# --- off by default: bit-identical to the physical plant of before ----------------------


def test_defaults_equal_the_stored_physical_plant_results():
    now = physical_results(physical())
    with np.load(REFERENCE) as ref:
        assert set(ref.files) == set(now)
        for key in ref.files:
            np.testing.assert_array_equal(now[key], ref[key], err_msg=key)


@pytest.mark.parametrize(
    "off",
    [
        Disturbances(coulomb=(0.0, 0.0, 0.0)),
        Disturbances(pulse_count=4, pulse_amplitude=0.0, pulse_width=0.1),
        Disturbances(pulse_count=0, pulse_amplitude=1.0, pulse_width=0.1),
    ],
)
def test_effects_switched_off_by_a_zero_change_nothing(off):
    base = ua_env.simulate_batch(physical(), PLANS, trajectories=True)
    other = ua_env.simulate_batch(physical(disturbances=off), PLANS, trajectories=True)
    np.testing.assert_array_equal(other.trajectories, base.trajectories)
    np.testing.assert_array_equal(other.energy, base.energy)


def test_sample_hold_changes_the_motion_and_its_effects_do_too():
    """Sample-and-hold alone evaluates the controller once per step instead of at every
    stage: close to, but not, the continuous controller; each effect moves it further."""
    base = ua_env.simulate(physical(), ROBUST_PLAN)
    held = ua_env.simulate(physical(disturbances=Disturbances(sample_hold=True)), ROBUST_PLAN)
    assert held.outcome == base.outcome
    gap = np.abs(held.states - base.states).max()
    assert 0.0 < gap < 0.2  # a zero-order hold of 10 ms: the same motion, not the same bits
    for change in ({"delay": 0.02}, {"torque_response": 0.5}, {"coulomb": (0.05,) * 3},
                   {"pulse_count": 2, "pulse_amplitude": 0.1, "pulse_width": 0.05}):  # fmt: skip
        d = Disturbances(sample_hold=True, seed=1, **change)
        moved = ua_env.simulate(physical(disturbances=d), ROBUST_PLAN)
        assert np.abs(moved.states[: moved.steps + 1] - held.states[: moved.steps + 1]).max() > 0


# --- every engine plays a plan to the same bits ----------------------------------------


def test_every_psc_engine_gives_the_same_result():
    scenario = physical(disturbances=DIGITAL)
    single = ua_env.simulate(scenario, ROBUST_PLAN)
    steps = single.steps  # DIGITAL's 30 ms delay runs this plan into the obstacle
    assert single.outcome == ua_env.Outcome.COLLISION
    batch = ua_env.simulate_batch(scenario, [ROBUST_PLAN] * 3, trajectories=True)
    for b in range(3):
        np.testing.assert_array_equal(batch.trajectories[b, : steps + 1],
                                      single.states.astype(np.float32))  # fmt: skip
        assert batch.energy[b] == single.energy and batch.steps[b] == steps
    np.testing.assert_array_equal(batch.final_state[0], single.states[-1])
    model = compile_model(scenario)
    rows = ua_env.simulate_batch([model, model], [ROBUST_PLAN])
    assert rows.energy[1] == single.energy

    env = gym.make("UnderactuatedAvoid-v0", scenario=scenario)
    env.reset(seed=0)
    for a in ROBUST_PLAN:
        _, _, terminated, _, info = env.step(a)
        if terminated:
            break
    np.testing.assert_array_equal(env.unwrapped.state, single.states[-1])
    assert info["score"] == single.score
    env.close()
    # the vector envs and advance_states: tests/test_controller_memory.py


def test_the_torque_engines_agree_with_the_motors_response():
    limits = dataclasses.replace(ua_env.load_scenario("paper").limits, torque=(1.0, 1.0))
    # no obstacle, so that no contact ends the episodes before the horizon
    scenario = physical(obstacles=(), limits=limits, disturbances=DIGITAL)
    rng = np.random.default_rng(3)
    # float32 values, so that the envs' float32 actions are these very numbers
    periods = rng.uniform(-0.05, 0.05, size=(100, 2)).astype(np.float32).astype(np.float64)
    torques = np.repeat(periods, 10, axis=0)  # one row per step, each held for 10 steps
    replay = ua_env.simulate_torques(scenario, torques)
    plain = ua_env.simulate_torques(dataclasses.replace(scenario, disturbances=dataclasses.replace(
        DIGITAL, torque_response=1.0)), torques)  # fmt: skip
    assert replay.steps == plain.steps == scenario.n_steps
    assert np.abs(replay.states - plain.states).max() > 1e-6  # the response acts
    env = gym.make("UnderactuatedAvoidTorque-v0", scenario=scenario, control_steps=10)
    env.reset(seed=0)
    for u in periods:
        env.step(u)
    np.testing.assert_array_equal(env.unwrapped.state, replay.states[-1])
    env.close()


def test_the_vector_envs_play_a_memoryless_digital_controller_as_the_scalar_ones():
    """Sample-and-hold without delay or response, with noise, pulses and Coulomb friction:
    nothing to remember, so the vector env steps as the scalar one."""
    memoryless = dataclasses.replace(DIGITAL, delay=0.0, torque_response=1.0)
    scenario = physical(disturbances=memoryless)
    single = ua_env.simulate(scenario, ROBUST_PLAN)
    intervals = single.steps // scenario.steps_per_interval
    vec = gym.make_vec("UnderactuatedAvoid-v0", num_envs=2, vectorization_mode="vector_entry_point",
                       scenario=scenario)  # fmt: skip
    vec.reset(seed=0)
    for a in ROBUST_PLAN[: min(intervals, len(ROBUST_PLAN) - 1)]:
        vec.step(np.full(2, a))
    index = min(intervals, len(ROBUST_PLAN) - 1) * scenario.steps_per_interval
    np.testing.assert_array_equal(vec.unwrapped.episodes.states[1], single.states[index])
    vec.close()


# --- the TOML table and the ranges -----------------------------------------------------


def test_disturbances_round_trip_through_toml(tmp_path):
    scenario = physical(disturbances=DIGITAL, uncertainty={"delay": [0.0, 0.04],
                        "torque_response": [0.5, 1.5], "coulomb": [0.0, 0.01]})  # fmt: skip
    path = tmp_path / "digital.toml"
    ua_env.save_scenario(scenario, path)
    text = path.read_text()
    assert "[disturbances]" in text and "sample_hold = true" in text
    assert ua_env.load_scenario(path) == scenario
    assert "disturbances" not in physical().to_dict()  # the files of today stay as they are


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"delay": 0.02}, "disturbances.delay needs sample_hold = true"),
        ({"sample_hold": True, "delay": 0.015}, "not a whole number of time steps"),
        ({"sample_hold": True, "torque_response": 2.5}, r"torque_response must lie in \(0, 2\]"),
        ({"sample_hold": True, "torque_response": 0}, "torque_response must lie in"),
        ({"sample_hold": 1}, "sample_hold must be true or false"),
        ({"coulomb": [0.1, -0.1, 0.0]}, r"disturbances.coulomb\[1\] must be >= 0"),
        ({"coulomb": [0.1]}, "coulomb has 1 entries for a 3-joint arm"),
        ({"pulse_count": 2, "pulse_amplitude": 0.1}, "pulse_width must be > 0"),
        ({"pulse_count": -1}, "pulse_count must be an integer >= 0"),
        ({"lag": 1}, "lag"),
    ],
)
def test_bad_disturbances_name_the_field(table, message):
    data = physical().to_dict()
    data["disturbances"] = table
    with pytest.raises(ScenarioError, match=message):
        ua_env.Scenario.from_dict(data)


def test_disturbances_need_the_physical_plant():
    with pytest.raises(ScenarioError, match="disturbances need plant = 'physical'"):
        dataclasses.replace(ua_env.load_scenario("paper"),
                            disturbances=Disturbances(sample_hold=True))  # fmt: skip


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"delay": [0.02, 0.01]}, "uncertainty.delay = .* has low > high"),
        ({"torque_response": [0.0, 1.0]}, r"torque_response = .* must lie within \(0, 2\]"),
        ({"coulomb": [-1.0, 0.0]}, r"uncertainty.coulomb\[0\] must be >= 0"),
        ({"delay": 0.01}, "uncertainty.delay must be a range"),
        ({"pulse_amplitude": [0.2, 0.1]}, "uncertainty.pulse_amplitude = .* has low > high"),
        ({"pulse_width": [0.0, 0.1]}, r"uncertainty.pulse_width = \[0.0, 0.1\] must be above 0"),
        ({"pulse_count": [1, 3]}, r"unknown key\(s\) \['pulse_count'\] in \[uncertainty\]"),
    ],
)
def test_bad_ranges_name_the_field(table, message):
    with pytest.raises(ScenarioError, match=message):
        physical(uncertainty=table)


def test_drawn_delays_are_whole_steps_within_the_range():
    scenario = physical(uncertainty={"delay": [0.0, 0.04], "torque_response": [0.5, 1.5],
                                     "coulomb": [0.0, 0.01]})  # fmt: skip
    models = ua_env.sample_models(scenario, 200, seed=5)
    assert set(models.delay_steps.tolist()) == {0, 1, 2, 3, 4}
    assert models.sample_hold.all()
    assert 0.5 <= models.torque_response.min() < models.torque_response.max() <= 1.5
    assert 0.0 <= models.coulomb.min() and models.coulomb.max() <= 0.01
    with pytest.raises(ScenarioError, match="holds no whole time step"):
        ua_env.sample_models(physical(uncertainty={"delay": [0.011, 0.019]}), 1, seed=0)
    # the earlier draws of a plant stay as they were (common random numbers)
    plain = ua_env.sample_models(physical(uncertainty={"masses": 0.05}), 20, seed=5)
    both = ua_env.sample_models(physical(uncertainty={"masses": 0.05, "delay": [0.0, 0.04]}),
                                20, seed=5)  # fmt: skip
    np.testing.assert_array_equal(both.plant_coupling, plain.plant_coupling)
    np.testing.assert_array_equal(both.noise_seed, plain.noise_seed)


def test_drawn_pulses_lie_in_their_ranges_one_draw_per_plant(tmp_path):
    ranges = {"masses": 0.05, "pulse_amplitude": [0.01, 0.05], "pulse_width": [0.05, 0.2]}
    scenario = physical(disturbances=Disturbances(pulse_count=2, pulse_width=0.1),
                        uncertainty=ranges)  # fmt: skip
    path = tmp_path / "pulses.toml"
    ua_env.save_scenario(scenario, path)
    assert ua_env.load_scenario(path) == scenario
    models = ua_env.sample_models(scenario, 50, seed=3)
    peaks = np.abs(models.pulse_amplitude)  # (plants, 2 pulses, 3 joints)
    assert peaks.shape == (50, 2, 3)
    per_plant = peaks.reshape(50, -1)
    np.testing.assert_array_equal(per_plant, per_plant[:, :1].repeat(6, axis=1))
    assert 0.01 <= per_plant.min() < per_plant.max() <= 0.05
    assert 0.05 <= models.pulse_width.min() < models.pulse_width.max() <= 0.2
    # the earlier draws of a plant stay as they were, and the pulses move the motion
    plain = ua_env.sample_models(physical(uncertainty={"masses": 0.05}), 50, seed=3)
    np.testing.assert_array_equal(models.plant_coupling, plain.plant_coupling)
    np.testing.assert_array_equal(models.noise_seed, plain.noise_seed)
    pushed = ua_env.simulate_batch(models, PLANS[:1], trajectories=True)
    calm = ua_env.simulate_batch(plain, PLANS[:1], trajectories=True)
    assert np.all(np.abs(pushed.trajectories - calm.trajectories).max(axis=(1, 2)) > 0)
    assert Uncertainty(pulse_amplitude=(0.0, 0.1)).scaled(0.5).pulse_amplitude == (0.0, 0.05)


# --- the independent loop --------------------------------------------------------------

_MASK = (1 << 64) - 1


def _splitmix(z: int) -> int:
    z = (z + 0x9E3779B97F4A7C15) & _MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
    return z ^ (z >> 31)


def _uniform(seed: int, step: int, channel: int) -> float:
    """docs/robustness.md: the top 53 bits of splitmix(splitmix(splitmix(seed) ^ step) ^ c)."""
    return (_splitmix(_splitmix(_splitmix(seed) ^ step) ^ channel) >> 11) * 2.0**-53


def _normal(seed: int, step: int, channel: int) -> float:
    """Box-Muller on the uniforms of channels 2 j and 2 j + 1 (the first in (0, 1])."""
    u1 = _uniform(seed, step, 2 * channel) + 2.0**-53
    u2 = _uniform(seed, step, 2 * channel + 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


class NumpyDigitalLoop:
    """The digital controller of docs/robustness.md, in plain numpy, for a 3-joint arm
    without obstacles and with the virtual force off (the controller is then the PSC law
    of eq. (19) and the passive rows of the nominal model)."""

    def __init__(self, nominal, true_arm, d: Disturbances):
        self.s, self.true_arm, self.d = nominal, true_arm, d
        self.h = nominal.time_step
        self.delay = round(d.delay / self.h)
        self.limit = np.asarray(nominal.limits.torque or (np.inf,) * 2)
        self.goal = np.asarray(nominal.goal)
        self.active = list(nominal.arm.active)
        self.passive = list(nominal.arm.passive)
        self.pulse_times = np.zeros((d.pulse_count, 3))
        self.pulse_signs = np.zeros((d.pulse_count, 3))
        for p in range(d.pulse_count):
            for i in range(3):
                c = 2**32 + 2 * (3 * p + i)
                self.pulse_times[p, i] = nominal.horizon * _uniform(d.seed, 0, c)
                self.pulse_signs[p, i] = 1.0 if _uniform(d.seed, 0, c + 1) >= 0.5 else -1.0

    def command(self, psc, xm):
        """(u_cmd, kappa) of PSC ``psc`` at the measured state ``xm`` (setpoint nominal)."""
        q, qd = xm[:3], xm[3:]
        mass, bias = paper_closed_form(self.s.arm, q, qd)
        kv, kp = np.asarray(self.s.controller.kv), np.asarray(self.s.controller.kp)
        controlled = list(psc_subsets(3, 2)[psc])
        free = [i for i in range(3) if i not in controlled]
        qdd = np.zeros(3)
        for i in controlled:  # eq. (19): q_d the goal, qdot_d the goal rates, qddot_d = 0
            qdd[i] = kv[i] * (self.goal[3 + i] - qd[i]) + kp[i] * (self.goal[i] - q[i])
        rows = self.passive
        m_pf = mass[np.ix_(rows, free)]
        rhs = -bias[rows] - mass[np.ix_(rows, controlled)] @ qdd[controlled]
        qdd[free] = np.linalg.solve(m_pf, rhs)
        kappa = np.abs(np.linalg.solve(m_pf, mass[np.ix_(rows, rows)])).sum(axis=1).max()
        return (mass @ qdd + bias)[self.active], kappa

    def acceleration(self, x, t, u):
        q, qd = x[:3], x[3:]
        mass, bias = paper_closed_form(self.true_arm, q, qd)
        tau = np.zeros(3)
        tau[self.active] = u
        tau -= np.asarray(self.d.friction) * qd + np.asarray(self.d.coulomb) * np.sign(qd)
        z = (t - self.pulse_times) / self.d.pulse_width
        tau += (self.d.pulse_amplitude * self.pulse_signs * np.exp(-0.5 * z**2)).sum(axis=0)
        return np.linalg.solve(mass, tau - bias)

    def run(self, plan):
        """(states (N + 1, 6), delivered torques (N, 2), u_k before the noise (N, 2))."""
        d, h = self.d, self.h
        x = np.asarray(self.s.start, dtype=float)
        states, measured, motors, held = [x.copy()], [], [], []
        u_prev = np.zeros(2)
        per_interval = self.s.steps_per_interval
        for k in range(self.s.n_steps):
            noise = np.array([d.q_noise * _normal(d.seed, k, j) for j in range(3)]
                             + [d.qd_noise * _normal(d.seed, k, 3 + j) for j in range(3)])
            measured.append(x + noise)
            xm = measured[max(k - self.delay, 0)]
            u_cmd, kappa = self.command(plan[k // per_interval], xm)
            if not kappa <= self.s.controller.singularity_limit:
                break
            u = np.clip(u_prev + d.torque_response * (u_cmd - u_prev), -self.limit, self.limit)
            u_prev = u
            held.append(u)
            u = u + np.array([d.torque_noise * _normal(d.seed, k, 6 + a) for a in range(2)])
            motors.append(u)
            t = k * h
            k1 = np.concatenate([x[3:], self.acceleration(x, t, u)])
            x2 = x + 0.5 * h * k1
            k2 = np.concatenate([x2[3:], self.acceleration(x2, t + 0.5 * h, u)])
            x3 = x + 0.5 * h * k2
            k3 = np.concatenate([x3[3:], self.acceleration(x3, t + 0.5 * h, u)])
            x4 = x + h * k3
            k4 = np.concatenate([x4[3:], self.acceleration(x4, t + h, u)])
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            states.append(x.copy())
        return np.array(states), np.array(motors), np.array(held)


def test_the_engine_follows_a_plain_numpy_digital_loop_step_by_step():
    # limits the commands reach (about a tenth of the steps saturate each motor)
    limits = dataclasses.replace(ua_env.load_scenario("paper").limits, torque=(0.6, 0.3))
    nominal = physical(obstacles=(), limits=limits, disturbances=DIGITAL)
    arm = nominal.arm
    true_arm = dataclasses.replace(
        arm, masses=tuple(m * f for m, f in zip(arm.masses, (1.03, 0.98, 1.04), strict=True)),
        lengths=tuple(v * f for v, f in zip(arm.lengths, (1.0, 1.02, 0.97), strict=True)),
        com=tuple(v * f for v, f in zip(arm.com, (1.0, 1.02, 0.97), strict=True)),
    )  # fmt: skip
    model = compile_model(nominal, plant=dataclasses.replace(nominal, arm=true_arm))
    n_steps = nominal.n_steps
    states = np.zeros((n_steps + 1, 6))
    torques = np.zeros((n_steps, 2))
    status, _, steps, _ = rollout(model, make_workspace(model), np.asarray(ROBUST_PLAN), False,
                                  np.zeros(6), states, np.zeros(n_steps + 1), torques)  # fmt: skip
    # Without the VSDM this plan runs into PSC 1's singularity late in the run: the numpy
    # loop must find it at the same step, and agree on every step before it.
    assert status == ua_env.Outcome.SINGULAR and steps > 600
    loop = NumpyDigitalLoop(nominal, true_arm, DIGITAL)
    expected, motors, held = loop.run(ROBUST_PLAN)
    assert len(expected) == steps + 1
    np.testing.assert_allclose(torques[:steps], motors, rtol=0, atol=1e-9)
    np.testing.assert_allclose(states[: steps + 1], expected, rtol=0, atol=1e-9)
    # the limits, the response and the pulses were all exercised
    assert (np.abs(held) == loop.limit).any()
    assert loop.pulse_times.shape == (3, 3) and np.abs(loop.pulse_signs).min() == 1.0
