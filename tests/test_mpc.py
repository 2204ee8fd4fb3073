"""The closed-loop receding-horizon controller ``mpc``: as a solver and as a policy.

The solver also runs the shared solver tests of ``tests/test_solvers.py`` (it is
registered); here: the closed loop on the nominal scenario never does worse than its own
first plan, its figures are the replay's, runs repeat by seed, and bad input is refused.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from optimizers import get_solver
from optimizers.solvers.mpc.batch import MPCBatchPolicy
from optimizers.solvers.mpc.nominal_solver import MPC
from optimizers.solvers.mpc.prediction import predict_rests
from optimizers.solvers.mpc.solver import MPCPolicy, MPCSettings
from ua_env import (
    Outcome,
    Uncertainty,
    UnderactuatedAvoidEnv,
    advance_states,
    evaluate_robustness,
    load_scenario,
    sample_models,
    simulate,
    simulate_batch,
)
from ua_env.physics.model_batch import take_rows

PAPER = load_scenario("paper")
OPTIMUM_SEQUENCE = [int(c) for c in "22212022101020120121"]  # the paper's certified optimum
SMALL = dict(first_budget=60, replan_budget=10, batch_size=8)
#: The physical plant with +-5 % model error and no sensor noise (so a hand-played closed
#: loop sees the same states as evaluate_robustness's).
UNCERTAIN = dataclasses.replace(
    PAPER, plant="physical",
    uncertainty=Uncertainty(masses=0.05, lengths=0.05, com=0.05, inertias=0.05),
)  # fmt: skip


def play_nominal(policy, scenario):
    """Run ``policy`` on the nominal model without noise; (applied sequence, summed E)."""
    policy.reset(scenario)
    state = np.asarray(scenario.start, dtype=np.float64)
    applied, energy = [], 0.0
    for j in range(scenario.n_intervals):
        applied.append(policy(state, j))
        step = advance_states(scenario, state[None, :], j, applied[-1])
        assert step.completed[0], f"the closed loop failed in interval {j}"
        energy += float(step.energy[0])
        state = step.state[0]
    return np.array(applied), energy


@pytest.fixture(scope="module")
def nominal_run():
    policy = MPCPolicy(**SMALL, seed=3)
    applied, energy = play_nominal(policy, PAPER)
    return policy, applied, energy


def test_closed_loop_never_worse_than_its_first_plan(nominal_run):
    policy, applied, energy = nominal_run
    first = simulate(PAPER, policy.first_plan)
    closed = simulate(PAPER, applied)
    assert first.outcome == Outcome.COMPLETED and closed.outcome == Outcome.COMPLETED
    assert closed.energy <= first.energy
    # The applied genes are the policy's final plan, and the summed interval energies are
    # the whole rollout's energy (what the replanner predicted).
    assert np.array_equal(applied, policy.plan)
    assert energy == pytest.approx(closed.energy, rel=1e-12)


def test_prediction_equals_the_rollout_of_the_whole_sequence():
    sequences = np.random.default_rng(0).integers(0, 3, size=(12, PAPER.n_intervals))
    whole = simulate_batch(PAPER, sequences)
    pred = predict_rests(PAPER, PAPER.start, 0, sequences)
    done = whole.completed
    assert np.array_equal(pred.outcome == 0, done)
    np.testing.assert_array_equal(pred.energy[done], whole.energy[done])
    np.testing.assert_array_equal(pred.min_clearance[done], whole.min_clearance[done])


def test_the_policy_repeats_by_seed(nominal_run):
    policy, applied, _ = nominal_run
    again, _ = play_nominal(MPCPolicy(**SMALL, seed=3), PAPER)
    assert np.array_equal(again, applied)
    # A reset reuses the first plan and replays the same episode.
    replay, _ = play_nominal(policy, PAPER)
    assert np.array_equal(replay, applied)


def test_solver_returns_the_better_of_first_plan_and_closed_loop():
    result = get_solver("mpc", **SMALL).solve(PAPER, budget=400, seed=5)
    extra = result.extra
    assert result.evaluations <= 400
    assert result.outcome == Outcome.COMPLETED
    assert extra["closed_loop_score"] <= extra["first_plan_score"]
    assert result.score == pytest.approx(extra["closed_loop_score"], rel=1e-12)
    assert result.score == simulate(PAPER, extra["closed_loop_sequence"]).score
    again = get_solver("mpc", **SMALL).solve(PAPER, budget=400, seed=5)
    assert np.array_equal(again.sequence, result.sequence)
    assert again.extra["first_plan"] == extra["first_plan"]


def test_margin_keeps_the_nominal_closed_loop_off_the_obstacle():
    """With a 5 mm margin the nominal closed loop keeps more clearance than without."""
    plain = simulate(PAPER, play_nominal(MPCPolicy(**SMALL, seed=1), PAPER)[0])
    kept = simulate(PAPER, play_nominal(MPCPolicy(**SMALL, seed=1, margin=0.005), PAPER)[0])
    assert kept.outcome == Outcome.COMPLETED
    assert kept.min_clearance >= min(0.005, plain.min_clearance)


def test_env_observation_gives_the_state():
    policy = MPCPolicy(**SMALL)
    policy.reset(PAPER)
    obs, _ = UnderactuatedAvoidEnv(scenario=PAPER).reset(seed=0)
    np.testing.assert_allclose(policy.measured_state(obs), PAPER.start, atol=1e-6)


def test_physical_nominal_model_is_planned_on():
    physical = dataclasses.replace(PAPER, plant="physical")
    policy = MPCPolicy(**SMALL)
    applied, _ = play_nominal(policy, physical)
    assert simulate(physical, applied).outcome == Outcome.COMPLETED


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(margin=-0.001), "margin"),
        (dict(margin=float("nan")), "margin"),
        (dict(hysteresis=1.0), "hysteresis"),
        (dict(replan_budget=0), "replan_budget"),
        (dict(first_budget=1.5), "first_budget"),
        (dict(plants=-1), "plants"),
        (dict(shift=-1), "shift"),
        (dict(estimation=-1.0), "estimation"),
        (dict(identify=1), "identify"),
        (dict(identify=-2), "identify"),
        (dict(identify=8, plants=4), "exclude each other"),
        (dict(identify=8, identify_noise=0.0), "identify_noise"),
        (dict(identify=8, identify_noise=float("inf")), "identify_noise"),
        (dict(identify=4, verify=8), "verify"),
        (dict(verify=2), "verify"),
        (dict(identify=8, verify=4, verify_margin=-0.01), "verify_margin"),
        (dict(identify=8, verify=4, verify_margin=float("nan")), "verify_margin"),
    ],
)
def test_bad_settings_are_refused(kwargs, message):
    with pytest.raises((ValueError, TypeError), match=message):
        MPCPolicy(**kwargs)


def test_bad_calls_are_refused():
    policy = MPCPolicy(**SMALL)
    with pytest.raises(RuntimeError, match="reset"):
        policy(PAPER.start, 0)
    policy.reset(PAPER)
    with pytest.raises(ValueError, match="observation"):
        policy(np.zeros(5), 0)
    with pytest.raises(ValueError, match="interval"):
        policy(PAPER.start, PAPER.n_intervals)
    with pytest.raises(ValueError, match="initial"):
        policy.reset(PAPER, initial=[0, 1])
    with pytest.raises(ValueError, match="budget of 7"):
        get_solver("mpc").solve(PAPER, budget=7)


def test_policy_and_solver_share_one_settings_object():
    assert MPCPolicy().settings == MPC().settings == MPCSettings()
    tuned = MPCSettings(margin=0.01, plants=3)
    assert MPCPolicy(tuned, hysteresis=0.1).settings == dataclasses.replace(tuned, hysteresis=0.1)
    with pytest.raises(TypeError, match="unknown_field"):
        MPCPolicy(unknown_field=1)


def test_predicted_costs_are_the_mean_over_the_training_plants():
    """With M training plants a rest's cost is the mean of its penalised scores on them,
    as whole rollouts of simulate_batch give them (failures included)."""
    policy = MPCPolicy(**SMALL, plants=3, plants_seed=7)
    policy.reset(UNCERTAIN)
    plants = sample_models(UNCERTAIN, 3, 7)  # no sensor noise to leave out
    sequences = np.array([policy.first_plan, [2] * 20, [0] * 20, OPTIMUM_SEQUENCE])
    whole = simulate_batch(take_rows(plants, np.tile(np.arange(3), 4)),
                           np.repeat(sequences, 3, axis=0))  # fmt: skip
    assert not whole.completed.all() and whole.completed.any()  # both kinds are checked
    expected = whole.score.reshape(4, 3).mean(axis=1)
    costs = policy.predicted_costs(UNCERTAIN.start, 0, sequences)
    np.testing.assert_allclose(costs, expected, rtol=1e-12)


def test_goal_margin_charges_a_rest_near_the_tolerance_as_a_miss():
    """With ``goal_margin`` the cost charges a rest as a miss unless it is predicted to end
    within the tolerance minus the margin: the paper's optimum, which ends inside the
    tolerance, costs its energy alone without the margin, and the score of a whole rollout
    on a scenario of that narrower tolerance with it."""
    sequence = np.array([OPTIMUM_SEQUENCE])
    error = float(simulate(PAPER, OPTIMUM_SEQUENCE).max_angle_error)
    assert error < PAPER.goal_tolerance
    narrow = dataclasses.replace(PAPER, goal_tolerance=error / 2)
    costs = {}
    for margin in (0.0, PAPER.goal_tolerance - error / 2):
        policy = MPCPolicy(**SMALL, goal_margin=margin)
        policy.reset(PAPER)
        costs[margin] = float(policy.predicted_costs(PAPER.start, 0, sequence)[0])
    energy, missed = simulate(PAPER, OPTIMUM_SEQUENCE).energy, simulate(narrow, OPTIMUM_SEQUENCE)
    assert costs[0.0] == pytest.approx(energy, rel=1e-12)
    assert costs[PAPER.goal_tolerance - error / 2] == pytest.approx(missed.score, rel=1e-12)
    assert missed.score > energy
    with pytest.raises(ValueError, match="goal_margin"):
        MPCPolicy(**SMALL, goal_margin=PAPER.goal_tolerance).reset(PAPER)


def test_goal_band_scales_a_rest_on_the_tolerances_edge_in_replanning_only():
    """With ``goal_band`` a replanned rest that ends within the band below the tolerance
    costs its energy times ``1 + (e - (tol - band)) / band``, one that ends deeper inside
    costs its energy alone; the first plan is searched without it (the same first plan,
    the same evaluations), and a band that leaves no tolerance is refused."""
    sequence = np.array([OPTIMUM_SEQUENCE])
    result = simulate(PAPER, OPTIMUM_SEQUENCE)
    error, energy = float(result.max_angle_error), float(result.energy)
    inside = PAPER.goal_tolerance - error  # the optimum's distance to the tolerance
    plain = MPCPolicy(**SMALL, seed=5)
    plain.reset(PAPER)
    wide = PAPER.goal_tolerance - error / 2  # reaches below the optimum's error
    for band, factor in [(inside / 2, 1.0), (wide, 1.0 + (error / 2) / wide)]:
        policy = MPCPolicy(**SMALL, seed=5, goal_band=band)
        policy.reset(PAPER)
        assert np.array_equal(policy.first_plan, plain.first_plan)
        assert policy.evaluations == plain.evaluations
        cost = float(policy.predicted_costs(PAPER.start, 0, sequence)[0])
        assert cost == pytest.approx(energy * factor, rel=1e-12)
    assert factor > 1.0
    with pytest.raises(ValueError, match="goal_band"):
        MPCPolicy(**SMALL, goal_band=PAPER.goal_tolerance).reset(PAPER)


def test_identical_training_plants_replan_as_the_nominal_model():
    """Two training plants of a scenario without uncertainty are the nominal plant twice:
    the robust replanner then makes the nominal one's decisions."""
    nominal, _ = play_nominal(MPCPolicy(**SMALL, seed=2), PAPER)
    robust, _ = play_nominal(MPCPolicy(**SMALL, seed=2, plants=2), PAPER)
    assert np.array_equal(robust, nominal)


@pytest.mark.parametrize("identify", [0, 8])
def test_batch_policy_is_one_controller_per_draw(identify):
    """evaluate_robustness with MPCBatchPolicy equals playing MPCPolicy by hand on each
    draw's plant, from a fresh reset each time (with identification too: each draw's
    controller has its own filter)."""
    models = sample_models(UNCERTAIN, 3, 11)
    policy = MPCPolicy(**SMALL, seed=4, margin=0.005, identify=identify)
    batch = MPCBatchPolicy(UNCERTAIN, policy)
    report = evaluate_robustness(UNCERTAIN, batch, models=models)
    for b in range(3):
        plant = take_rows(models, [b])
        policy.reset(UNCERTAIN)
        state = np.asarray(UNCERTAIN.start, dtype=np.float64)
        energy, outcome = 0.0, Outcome.COMPLETED
        for j in range(UNCERTAIN.n_intervals):
            step = advance_states(plant, state[None, :], j, [policy(state, j)])
            energy += float(step.energy[0])
            state = step.state[0]
            if not step.completed[0]:
                outcome = int(step.outcome[0])
                break
        assert report.outcome[b] == outcome
        assert report.energy[b] == energy
        assert np.array_equal(batch.controllers[b].plan, policy.plan)
    assert len(batch.replan_seconds) == sum(len(c.replan_seconds) for c in
                                            batch.controllers.values())  # fmt: skip
    # A second evaluation starts over at interval 0: the same figures.
    again = evaluate_robustness(UNCERTAIN, batch, models=models)
    np.testing.assert_array_equal(again.energy, report.energy)


def test_estimation_finds_the_training_plant_that_is_the_arm():
    """Played on training plant 1 itself (no noise), plant 1 predicts every measured
    state exactly: its weight is the largest and soon nearly all; without estimation the
    weights stay equal."""
    plants = sample_models(UNCERTAIN, 3, 5)
    arm = take_rows(plants, [1])
    for estimation, expected in [(1.0, None), (0.0, np.full(3, 1 / 3))]:
        policy = MPCPolicy(**SMALL, plants=3, plants_seed=5, estimation=estimation)
        policy.reset(UNCERTAIN)
        state = np.asarray(UNCERTAIN.start, dtype=np.float64)
        for j in range(6):
            step = advance_states(arm, state[None, :], j, [policy(state, j)])
            assert step.completed[0]
            state = step.state[0]
        if expected is None:
            assert int(np.argmax(policy.plant_weights)) == 1
            assert policy.plant_weights[1] > 0.99
        else:
            np.testing.assert_array_equal(policy.plant_weights, expected)
        # A fork starts with equal weights again.
        np.testing.assert_array_equal(policy.fork().plant_weights, np.full(3, 1 / 3))


def test_identification_without_model_error_replans_as_the_nominal_model():
    """Without model error every member is the nominal arm, so is the identified one: the
    identifying replanner makes the nominal one's decisions."""
    physical = dataclasses.replace(PAPER, plant="physical")
    reference = MPCPolicy(**SMALL, seed=2)
    nominal, _ = play_nominal(reference, physical)
    assert not np.array_equal(nominal, reference.first_plan)  # the closed loop replans
    for verify in [0, 4]:  # the check on the members passes what completes on the arm
        policy = MPCPolicy(**SMALL, seed=2, identify=4, verify=verify)
        identified, _ = play_nominal(policy, physical)
        assert np.array_equal(identified, nominal)
        assert policy.identified is not None  # it did replan on the identified arm


def test_a_check_no_plan_passes_keeps_the_first_plan():
    """With a verify margin no arm can clear (5 m: the arm reaches 0.9 m), every replanned
    rest is refused once the filter has measured the arm (from interval 1 on; at interval
    0 there is nothing to check against), and the closed loop plays the plan it had then."""
    plant = sample_models(UNCERTAIN, 1, 32)
    policy = MPCPolicy(**SMALL, seed=1, identify=4, verify=2, verify_margin=5.0)
    policy.reset(UNCERTAIN)
    state = np.asarray(UNCERTAIN.start, dtype=np.float64)
    applied = []
    for j in range(UNCERTAIN.n_intervals):
        applied.append(policy(state, j))
        if j == 0:
            held = policy.plan.copy()
        step = advance_states(plant, state[None, :], j, [applied[-1]])
        if not step.completed[0]:
            break
        state = step.state[0]
    assert len(applied) > 1
    assert applied == list(held[: len(applied)])


def test_identification_replans_on_the_identified_arm():
    """Played on a true arm, from the second interval on the replanner's costs are the
    scores of whole rollouts (simulate_batch) on the filter's mean arm, and its kernel work
    counts the members' one interval each."""
    plant = sample_models(UNCERTAIN, 1, 31)
    policy = MPCPolicy(**SMALL, identify=6, plants_seed=2)
    policy.reset(UNCERTAIN)
    assert policy.identified is None  # nothing measured yet: the nominal model
    state = np.asarray(UNCERTAIN.start, dtype=np.float64)
    for j in range(3):
        step = advance_states(plant, state[None, :], j, [policy(state, j)])
        state = step.state[0]
    identified = policy.ensemble.mean_model()
    for name in ("plant_coupling", "plant_inertias", "plant_lengths"):
        np.testing.assert_array_equal(getattr(policy.identified, name), getattr(identified, name))
    nominal = sample_models(dataclasses.replace(UNCERTAIN, uncertainty=Uncertainty()), 1, 0)
    assert not np.array_equal(identified.plant_coupling, nominal.plant_coupling)
    sequences = np.array([policy.plan, [2] * 20, OPTIMUM_SEQUENCE])
    whole = simulate_batch(take_rows(identified, [0, 0, 0]), sequences)
    costs = policy.predicted_costs(UNCERTAIN.start, 0, sequences)
    np.testing.assert_allclose(costs, whole.score, rtol=1e-12)
    # Work: 3 replans of the candidates' intervals, the last two with 6 member rows each.
    candidates = policy.interval_rows - 2 * 6
    assert 0 < candidates <= 3 * SMALL["replan_budget"] * UNCERTAIN.n_intervals
