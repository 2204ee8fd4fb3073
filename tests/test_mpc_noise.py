"""MPC under sensor noise: the filter's state estimate (``track_state``, ``reforecast``) and
the switch the members must back (``verify_cost``), docs/robustness.md "Measured: mpc against the
open-loop plans".

The truths are the plant's own: the true state of the stepper the run is played on, the
measurement the engine's controller makes of it (``measured_state``, the same draws), and
the nominal closed loop, whose decisions a filter on an arm without model error or noise
must repeat.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from optimizers.solvers.mpc.estimation import ArmEnsemble
from optimizers.solvers.mpc.solver import MPCPolicy
from ua_env import Uncertainty, advance_states, load_scenario, robustness_sweep, simulate
from ua_env.physics.model import compile_model
from ua_env.physics.outcome import Outcome
from ua_env.physics.plant import measured_state
from ua_env.rollouts.stepper import IntervalStepper
from ua_env.scenarios.plant import Disturbances

PAPER = load_scenario("paper")
PHYSICAL = dataclasses.replace(PAPER, plant="physical")
SMALL = dict(first_budget=60, replan_budget=10, batch_size=8)
#: The benchmark's prior (+-5 % on every parameter, 1 mrad and 10 mrad/s of sensor noise).
TOLD = dataclasses.replace(PHYSICAL, uncertainty=Uncertainty(
    masses=0.05, lengths=0.05, com=0.05, inertias=0.05, q_noise=1e-3, qd_noise=1e-2))  # fmt: skip
TRACKING = dict(SMALL, identify=8, verify=4, verify_margin=0.002, track_state=True,
                verify_cost=True, hysteresis=0.02, margin=0.005)  # fmt: skip


def play_nominal(policy, scenario):
    """The closed loop on the nominal model without noise: the applied PSCs."""
    policy.reset(scenario)
    state = np.asarray(scenario.start, dtype=np.float64)
    applied = []
    for j in range(scenario.n_intervals):
        applied.append(policy(state, j))
        step = advance_states(scenario, state[None, :], j, applied[-1])
        assert step.completed[0]
        state = step.state[0]
        if policy.ensemble is not None and j > 0:
            # Without model error or noise the estimate is the measured state to the bit.
            assert policy.ensemble.noise.max() == 0.0
    return np.array(applied)


def test_tracking_without_noise_or_model_error_is_the_nominal_closed_loop():
    """Every member is the nominal arm and every measurement exact: the estimate is the
    state, the members back what the nominal replanner wants, so the decisions (and the
    guarantee of tests/test_mpc.py: never worse than the first plan) are the nominal's."""
    reference = MPCPolicy(**SMALL, seed=2)
    nominal = play_nominal(reference, PHYSICAL)
    policy = MPCPolicy(**dict(SMALL, identify=4, verify=2, track_state=True, verify_cost=True),
                       seed=2)  # fmt: skip
    tracked = play_nominal(policy, PHYSICAL)
    assert np.array_equal(tracked, nominal)
    assert not np.array_equal(nominal, reference.first_plan)  # it did replan
    first = simulate(PHYSICAL, policy.first_plan)
    closed = simulate(PHYSICAL, tracked)
    assert closed.outcome == Outcome.COMPLETED and closed.energy <= first.energy


#: The paper arm on the physical plant with no noise and no model error stated, as the
#: ua-bench-v3 entries of ua-robust-v2 state none: the filter's floor is 0.1 mrad, 1 mrad/s.
UNTOLD = dataclasses.replace(PHYSICAL, uncertainty=Uncertainty())


def noisy_run(settings, level: float, intervals: int, seed: int = 5, scenario=TOLD):
    """Play ``settings``' policy on the nominal arm of ``scenario`` with ``level`` rad/s of
    rate noise for ``intervals`` intervals; per interval (true, measured, planned-from)
    states."""
    model = compile_model(scenario, disturbances=Disturbances(qd_noise=level, seed=seed))
    stepper = IntervalStepper(model)
    stepper.reset()
    policy = MPCPolicy(**settings, seed=1)
    policy.reset(scenario)
    rows = []
    for j in range(intervals):
        true = stepper.state.copy()
        measured = measured_state(true, j * model.steps_per_interval, model.q_noise,
                                  model.qd_noise, model.noise_seed)  # fmt: skip
        psc = policy(measured, j)
        rows.append((true, measured, policy._last[0].copy()))
        assert stepper.step(j, psc)[0] == Outcome.COMPLETED
    return policy, np.array(rows)


def test_the_estimate_filters_rate_noise_the_controller_was_not_told():
    """At 0.2 rad/s of rate noise (20 times the 10 mrad/s the prior states) the estimated
    rates are at least twice as close to the true ones as the measured rates, and the
    noise the filter estimates is within a factor of two of the true 0.2 rad/s."""
    n = PAPER.n_joints
    policy, rows = noisy_run(TRACKING, 0.2, 8)
    true, measured, planned = rows[1:, 0], rows[1:, 1], rows[1:, 2]
    rms = lambda a: float(np.sqrt(np.mean(a**2)))  # noqa: E731
    assert rms(planned[:, n:] - true[:, n:]) < 0.5 * rms(measured[:, n:] - true[:, n:])
    assert 0.1 < policy.ensemble.noise[n] < 0.4
    # The angles, measured to 1 mrad, stay close: the estimate does not trade them away.
    assert rms(planned[:, :n] - true[:, :n]) < 0.01
    # Interval 0 plans from the scenario's start, where the arm is.
    np.testing.assert_array_equal(rows[0, 2], TOLD.start)


@pytest.mark.parametrize("seed", [5, 6])
def test_reforecast_filters_rate_noise_on_a_scenario_that_states_none(seed):
    """0.1 rad/s of rate noise on an arm whose scenario states no noise: the first forecast
    assumes the 1 mrad/s floor, its spread is far below the motion the noisy controller
    made, the angles' innovation passes for a push and the estimate is the noisy
    measurement itself; with ``reforecast`` the members are rolled again at the noise the
    innovation shows, and the estimated rates are at least three times closer to the true
    ones than the measured rates (without it, within 20 % of them)."""
    n = PAPER.n_joints
    rms = lambda a: float(np.sqrt(np.mean(a**2)))  # noqa: E731
    errors = {}
    for reforecast in (False, True):
        _, rows = noisy_run(dict(TRACKING, reforecast=reforecast), 0.1, 8, seed, UNTOLD)
        true, measured, planned = rows[1:, 0], rows[1:, 1], rows[1:, 2]
        errors[reforecast] = rms(planned[:, n:] - true[:, n:]) / rms(measured[:, n:] - true[:, n:])
        if not reforecast:  # interval 1: the fallback to the measurement, to the bit
            np.testing.assert_array_equal(rows[1, 2], rows[1, 1])
    assert errors[False] > 0.7 and errors[True] < errors[False] / 3


def test_reforecast_without_noise_or_model_error_is_the_nominal_closed_loop():
    """No innovation, no second forecast: the decisions are the nominal replanner's."""
    nominal = play_nominal(MPCPolicy(**SMALL, seed=2), PHYSICAL)
    settings = dict(SMALL, identify=4, verify=2, track_state=True, verify_cost=True,
                    guard=True, reforecast=True)  # fmt: skip
    np.testing.assert_array_equal(play_nominal(MPCPolicy(**settings, seed=2), PHYSICAL), nominal)


def test_without_tracking_the_measured_state_is_planned_from():
    settings = {k: v for k, v in TRACKING.items() if k not in ("track_state",)}
    _, rows = noisy_run(settings, 0.2, 3)
    np.testing.assert_array_equal(rows[:, 2], rows[:, 1])


def test_a_switch_the_members_do_not_back_is_refused():
    """The members' check with a cost backing passes a rest that beats the kept one on
    them and refuses the same pair the other way round, and refuses both when the
    hysteresis asks for more than any rest can beat."""
    policy, _ = noisy_run(TRACKING, 0.05, 4)
    j, ensemble = 3, policy.ensemble  # the last interval planned: the members' states are of it
    state = policy._last[0]
    good = policy.plan[j:].copy()
    bad = np.full_like(good, 2)
    bad[-3:] = 0  # the last intervals under PSC 0 leave the passive joint to drift

    def backed(new, kept, hysteresis=0.0):
        return ensemble.clears_on_members(state, j, new, 4, 0.0, memory=policy._memory,
                                          backing=(kept, policy._costs, hysteresis))[0]

    verdicts = backed(good, bad), backed(bad, good)
    assert verdicts[0] != verdicts[1]
    better, worse = (good, bad) if verdicts[0] else (bad, good)
    assert not backed(better, worse, hysteresis=1.0 - 1e-12)


@pytest.mark.parametrize("reforecast", [False, True])
def test_a_push_the_forecast_missed_is_followed(reforecast):
    """Angles measured 0.2 rad off the nominal forecast, far beyond the told noise and the
    members' spread (a push), are no noise: the estimate is the measured state itself
    (the update's gain alone would come close to it, not to the bit); a second forecast
    at the noise the rates show does not smooth the push away."""
    ensemble = ArmEnsemble(TOLD, 8, seed=0, track_state=True, reforecast=reforecast)
    start = np.asarray(TOLD.start, dtype=np.float64)
    ensemble.begin(start, start)
    pushed = advance_states(TOLD, start[None, :], 0, 2).state[0]
    pushed[: PAPER.n_joints] += 0.2
    ensemble.update(start, 0, 2, pushed)
    np.testing.assert_array_equal(ensemble.estimate, pushed)


def test_reforecast_once_forecasts_again_at_the_first_update_only():
    """Rates measured off the members' forecast by 0.1, 0.3 and 0.9 rad/s at three
    intervals in a row, on a scenario that states no noise: each time beyond twice the
    noise estimated so far, so ``reforecast`` forecasts again at every one; with
    ``reforecast_once`` only at the first, whose forecast knew only the stated noise."""
    n = PAPER.n_joints
    start = np.asarray(UNTOLD.start, dtype=np.float64)

    def filtered(once):
        ensemble = ArmEnsemble(UNTOLD, 8, seed=0, track_state=True, reforecast=True,
                               reforecast_once=once)  # fmt: skip
        ensemble.begin(start, start)
        state = start
        for j in range(3):
            measured = advance_states(UNTOLD, state[None, :], j, 2).state[0]
            measured[n:] += 0.1 * 3**j
            ensemble.update(state, j, 2, measured)
            state = measured
        return ensemble.reforecasts

    assert filtered(False) == [0, 1, 2]
    assert filtered(True) == [0]


def test_a_noisy_closed_loop_repeats_by_seed():
    """The velocity-noise criterion run twice with the tracking controller: the same final
    errors and outcomes to the bit (the filter draws no random numbers beyond its seeds)."""
    from optimizers.solvers.mpc.batch import MPCBatchPolicy

    results = []
    for _ in range(2):
        policy = MPCBatchPolicy(TOLD, MPCPolicy(**TRACKING, seed=3))
        sweep = robustness_sweep(policy, TOLD, criteria=["velocity_noise"],
                                 levels={"velocity_noise": [0.2]}, repeats=1)  # fmt: skip
        results.append(sweep.criteria["velocity_noise"])
    np.testing.assert_array_equal(results[0].final_error, results[1].final_error)
    np.testing.assert_array_equal(results[0].outcome, results[1].outcome)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(track_state=True), "track_state"),
        (dict(identify=4, track_state=1), "track_state"),
        (dict(identify=4, verify_cost=True), "verify_cost"),
        (dict(identify=4, verify=2, verify_cost="yes"), "verify_cost"),
        (dict(identify=4, reforecast=True), "reforecast"),
        (dict(identify=4, track_state=True, reforecast=0), "reforecast"),
        (dict(identify=4, track_state=True, reforecast_once=True), "reforecast_once"),
    ],
)
def test_bad_tracking_settings_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        MPCPolicy(**kwargs)


@pytest.mark.parametrize(
    ("arguments", "words"),
    [
        (["--first-draw", "-1"], "--first-draw must be in 0 .. 98"),
        (["--first-draw", "99"], "--first-draw must be in 0 .. 98"),
        (["--range", "0.08", "--draws", "300", "--first-draw", "800"], "in 0 .. 700"),
    ],
)
def test_bench_mpc_refuses_draws_beyond_the_set_in_one_line(arguments, words):
    """``bench_mpc.py --first-draw K``: K + --draws must stay within the draws it may take
    (the 100 held-out plants, or 1000 of a seed), refused before any work with exit 2."""
    root = Path(__file__).resolve().parents[1]
    done = subprocess.run([sys.executable, str(root / "benchmarks" / "bench_mpc.py"),
                           "--draws", "2", *arguments], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(root)}, timeout=300)  # fmt: skip
    assert done.returncode == 2
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("bench_mpc.py: error: ") and words in last, last
    assert done.stdout == ""


@pytest.mark.parametrize(
    "arguments",
    [
        ["--entry", "middle-circle-physical", "--every-rest", "5"],
        ["--entry", "middle-circle-physical", "--diagnose", "--every-rest", "14"],
    ],
)
def test_probe_refuses_costing_every_rest_without_a_diagnosis_or_beyond_its_limit(arguments):
    """``probe_mpc_noise.py --every-rest L`` needs ``--diagnose`` and L <= 13 (3^13 rests),
    refused before any work with exit 2 and one line."""
    root = Path(__file__).resolve().parents[1]
    done = subprocess.run([sys.executable, str(root / "benchmarks" / "probe_mpc_noise.py"),
                           *arguments], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(root)}, timeout=300)  # fmt: skip
    assert done.returncode == 2
    last = done.stderr.strip().splitlines()[-1]
    assert last == ("probe_mpc_noise.py: error: --every-rest needs --diagnose and must be in "
                    "1 .. 13 (3^13 = 1594323 rests for three PSCs)"), last
    assert done.stdout == ""
