"""evaluate_robustness against independent truths: zero uncertainty is the nominal
simulate; an open-loop plan equals the policy that replays it; the statistics are those of
their definitions; and the robust objective with one nominal plant is the nominal score."""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np
import pytest

import ua_env
from optimizers.solvers.robust import RobustObjective
from ua_env.rollouts.robustness import cvar, wilson_interval

OPTIMUM = [int(c) for c in "22212022101020120121"]  # the paper's certified optimum
NOISY = {"masses": 0.05, "lengths": 0.05, "com": 0.05, "inertias": 0.05,
         "q_noise": 1e-3, "qd_noise": 1e-2, "torque_noise": 1e-3,
         "friction": [0.0, 1e-3]}  # fmt: skip


@pytest.fixture(scope="module")
def physical():
    return dataclasses.replace(ua_env.load_scenario("paper"), plant="physical")


@pytest.mark.parametrize("plant", ["paper", "physical"])
@pytest.mark.parametrize("sequence", [OPTIMUM, [2] * 20, [0] * 20])
def test_zero_uncertainty_equals_the_nominal_simulate(plant, sequence):
    scenario = dataclasses.replace(ua_env.load_scenario("paper"), plant=plant)
    nominal = ua_env.simulate(scenario, sequence)
    report = ua_env.evaluate_robustness(scenario, sequence, n_models=5, seed=3)
    assert report.success_rate == (1.0 if nominal.reached_goal else 0.0)
    np.testing.assert_array_equal(report.energy, np.full(5, nominal.energy))
    np.testing.assert_array_equal(report.score, np.full(5, nominal.score))
    np.testing.assert_array_equal(report.min_clearance, np.full(5, nominal.min_clearance))
    if nominal.reached_goal:
        assert report.energy_mean == nominal.energy
    else:  # E mean is over the successful rollouts
        assert report.energy_mean is None


def test_a_replaying_policy_gives_the_open_loop_numbers(physical):
    models = ua_env.sample_models(physical, 24, 11, uncertainty=NOISY)
    seen = []

    def replay(observations, measured, interval):
        seen.append((observations.shape, observations.dtype, measured.shape, interval))
        return np.full(len(observations), OPTIMUM[interval], dtype=np.int64)

    open_loop = ua_env.evaluate_robustness(physical, OPTIMUM, models=models)
    closed = ua_env.evaluate_robustness(physical, replay, models=models)
    assert open_loop.mode == "open-loop" and closed.mode == "closed-loop"
    for name in ("outcome", "energy", "score", "steps", "min_clearance", "final_error"):
        np.testing.assert_array_equal(getattr(closed, name), getattr(open_loop, name), name)
    assert len(np.unique(open_loop.energy)) == 24  # the draws really differ
    assert open_loop.successes < 24  # and some collide
    assert seen[0] == ((24, 28), np.float32, (24, 6), 0)
    # Rows that failed are no longer asked; once all have, the policy is not called again.
    rows = [shape[0] for shape, *_ in seen]
    assert rows == sorted(rows, reverse=True) and len(seen) < 20


def test_the_policy_sees_the_measured_state(physical):
    """At interval 0 every row measures the start plus its own noise draw (q_noise std)."""
    models = ua_env.sample_models(physical, 200, 5, uncertainty={"q_noise": 0.01})
    first = {}

    def policy(observations, measured, interval):
        first.setdefault(interval, measured.copy())
        return np.full(len(observations), 2)

    ua_env.evaluate_robustness(physical, policy, models=models)
    error = first[0][:, :3] - np.asarray(physical.start[:3])
    assert 0.008 < error.std() < 0.012
    np.testing.assert_array_equal(first[0][:, 3:], 0.0)  # no rate noise asked for


def test_statistics_follow_their_definitions(physical):
    report = ua_env.evaluate_robustness(physical, OPTIMUM, n_models=40, seed=2,
                                        uncertainty=NOISY)  # fmt: skip
    k, n = report.successes, 40
    assert k == int(np.sum((report.outcome == 0) & (report.final_error <= 0.05)))
    assert report.completions == int(np.sum(report.outcome == 0)) >= k
    low, high = report.success_interval
    assert low <= k / n <= high
    worst = np.sort(report.score)[-4:]  # ceil(0.1 * 40) = 4 worst
    assert report.score_cvar == pytest.approx(worst.mean(), rel=1e-15)
    counts = report.outcome_counts()
    assert sum(counts.values()) == 40
    d = report.to_dict()
    assert d["successes"] == k and d["min_clearance_quantiles"]["q00"] == report.min_clearance.min()
    assert "success" in report.summary()


def test_wilson_interval_and_cvar_against_hand_values():
    # Wilson, 95 %: 39 of 40 -> (0.8712, 0.9956) (Newcombe 1998's formula, worked by hand).
    low, high = wilson_interval(39, 40)
    assert low == pytest.approx(0.87119, abs=1e-4) and high == pytest.approx(0.99557, abs=1e-4)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0
    assert cvar([1, 2, 3, 4, 5, 6, 7, 8, 9, 10], 0.9) == 10
    assert cvar([1, 2, 3, 4, 5, 6, 7, 8, 9, 10], 0.8) == 9.5
    assert cvar(np.arange(7.0), 0.0) == 3.0


def test_results_do_not_depend_on_threads(physical):
    models = ua_env.sample_models(physical, 16, 1, uncertainty=NOISY)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = ua_env.evaluate_robustness(physical, OPTIMUM, models=models)
    finally:
        numba.set_num_threads(before)
    many = ua_env.evaluate_robustness(physical, OPTIMUM, models=models)
    np.testing.assert_array_equal(one.score, many.score)


def test_heldout_evaluation_and_bad_plans(physical):
    report = ua_env.evaluate_robustness(physical, OPTIMUM, n_models=8, heldout=True,
                                        uncertainty=NOISY)  # fmt: skip
    assert report.heldout and report.seed is None and report.n_models == 8
    with pytest.raises(ValueError, match="^plan must have shape"):
        ua_env.evaluate_robustness(physical, [2] * 19, n_models=2)
    with pytest.raises(TypeError, match="the policy must return 2 integer PSC indices"):
        ua_env.evaluate_robustness(physical, lambda o, m, k: np.full(len(o), 2.0), n_models=2)


@pytest.mark.parametrize("plant", ["paper", "physical"])
def test_robust_objective_with_one_nominal_plant_is_the_nominal_score(plant):
    scenario = dataclasses.replace(ua_env.load_scenario("paper"), plant=plant)
    sequences = np.random.default_rng(0).integers(0, 3, size=(30, 20))
    sequences[0] = OPTIMUM
    nominal = ua_env.simulate_batch(scenario, sequences).score
    for statistic in ("mean", "cvar"):
        objective = RobustObjective(models=1, statistic=statistic, plant=None).bind(scenario, 0)
        np.testing.assert_array_equal(objective.scores(sequences), nominal)


def test_robust_objective_statistics_and_margin(physical):
    options = RobustObjective(models=6, statistic="cvar", alpha=0.5, uncertainty=NOISY)
    objective = options.bind(physical, 4)
    sequences = np.array([OPTIMUM, [2] * 20])
    per_plant = objective.rollout_scores(sequences)
    expected = ua_env.simulate_batch(objective.models, sequences[1:]).score
    np.testing.assert_array_equal(per_plant[1], expected)
    np.testing.assert_allclose(  # the worst ceil(0.5 * 6) = 3, summed in another order
        objective.scores(sequences), np.sort(per_plant, axis=1)[:, -3:].mean(axis=1), rtol=1e-14
    )
    # A margin beyond every clearance charges goal-reaching rollouts, in proportion. PSC 2
    # throughout misses the goal: charged nothing at the default tolerance (it already ranks
    # below every goal-reaching plan), charged as a success when every completion counts.
    with_margin = dataclasses.replace(options, clearance_margin=10.0)
    result = ua_env.simulate_batch(objective.models, sequences[1:])
    assert (result.outcome == 0).any() and not result.reached_goal.any()
    np.testing.assert_array_equal(with_margin.bind(physical, 4).rollout_scores(sequences[1:])[0],
                                  result.score)  # fmt: skip
    lenient = dataclasses.replace(physical, goal_tolerance=math.inf)
    margin = with_margin.bind(lenient, 4)
    charged = margin.rollout_scores(sequences[1:])[0]
    result = ua_env.simulate_batch(margin.models, sequences[1:])
    done = result.reached_goal
    assert done.any()
    n_c = physical.n_steps * objective.models.step_cost_bound[0]
    np.testing.assert_allclose(
        charged[done], result.score[done] + n_c * (10.0 - result.min_clearance[done]) / 10.0
    )


def test_robust_solve_keeps_the_nominal_path_and_counts_sequences(physical):
    from optimizers.solvers.registry import get_solver as make_solver

    solver = make_solver("random")
    plain = solver.solve("paper", budget=64, seed=1)
    again = make_solver("random").solve("paper", budget=64, seed=1)
    assert plain.history == again.history and "robust" not in plain.extra
    robust = make_solver("random").solve(
        physical, budget=64, seed=1, robust={"models": 4, "uncertainty": NOISY}
    )
    assert robust.evaluations == 64
    assert robust.extra["robust"]["rollouts"] == 64 * 4
    assert math.isfinite(robust.extra["robust"]["best_score"])
    with pytest.raises(ValueError, match="unknown robust option"):
        make_solver("random").solve(physical, budget=8, robust={"model": 4})
