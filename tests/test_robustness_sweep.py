"""ua_env.robustness_sweep: RealAIGym's six criteria on the physical plant (docs/robustness.md,
"The robustness sweep"). Scores are checked against single ``simulate`` runs with the same
disturbances, not against stored numbers."""

from __future__ import annotations

import csv
import dataclasses
import json

import numpy as np
import pytest

import ua_env
from optimizers.solvers.robust import RobustObjective
from ua_env.physics.model import Disturbances
from ua_env.rollouts.robustness import EVALUATION_SEED, EVALUATION_SEEDS
from ua_env.rollouts.robustness_sweep import CRITERIA, default_levels
from ua_env.rollouts.sampling import draw_plants
from ua_env.scenarios.robust_benchmark import benchmark_scenario

PHYSICAL = ua_env.load_scenario("paper").with_plant("physical")
# Found by robust `receding` with the goal rule (docs/robustness.md): it reaches the goal
# on the nominal physical arm, and a long enough delay makes it miss.
GOAL_PLAN = [int(c) for c in "21222120202112200201"]
CONSTANT = [2] * 20  # completes on the nominal arm, 0.46 rad from the goal


def test_the_delay_score_is_the_fraction_of_delays_simulate_reaches_the_goal_at():
    sweep = ua_env.robustness_sweep(GOAL_PLAN, PHYSICAL, criteria=["delay"])
    delay = sweep.criteria["delay"]
    h = PHYSICAL.time_step
    np.testing.assert_allclose(delay.levels, np.arange(5) * h)  # 0 .. 40 ms in whole steps
    single = []
    for level in delay.levels:
        d = Disturbances(sample_hold=True, delay=float(level), seed=sweep_seed(0))
        run = ua_env.simulate(dataclasses.replace(PHYSICAL, disturbances=d), GOAL_PLAN)
        single.append(run.reached_goal)
    single = np.array(single)
    # The hand-computed case: reached at no delay, missed beyond some delay X.
    assert single[0] and not single[-1]
    x = delay.levels[np.flatnonzero(single).max()]
    assert np.array_equal(single, delay.levels <= x)
    assert np.array_equal(delay.success[0, :, 0], single)
    assert delay.score == pytest.approx(np.mean(delay.levels <= x))
    assert sweep.score == delay.score  # one criterion: the overall mean is its score


def sweep_seed(repeat: int, seed: int = EVALUATION_SEED) -> int:
    """The noise seed the sweep gives repeat ``repeat`` (see the module docstring)."""
    return draw_plants(PHYSICAL, repeat + 1, seed, uncertainty=ua_env.Uncertainty())[
        repeat
    ].disturbances.seed


def test_a_noisy_level_is_passed_when_more_than_half_its_repeats_reach_the_goal():
    levels = {"torque_noise": [0.0, 0.02, 0.04]}
    sweep = ua_env.robustness_sweep(GOAL_PLAN, PHYSICAL, criteria=["torque_noise"],
                                    levels=levels, repeats=4)  # fmt: skip
    noise = sweep.criteria["torque_noise"]
    for i, level in enumerate(levels["torque_noise"]):
        reached = [
            ua_env.simulate(dataclasses.replace(PHYSICAL, disturbances=Disturbances(
                torque_noise=level, seed=sweep_seed(r))), GOAL_PLAN).reached_goal
            for r in range(4)
        ]  # fmt: skip
        assert list(noise.success[0, i]) == reached
        assert noise.passed[0, i] == (sum(reached) > 2)  # 2 of 4 is not more than half
    assert noise.score == pytest.approx(noise.passed.mean())


def test_a_plan_that_completes_far_from_the_goal_scores_zero():
    small = {name: levels[:: max(1, len(levels) // 4)]
             for name, levels in default_levels(PHYSICAL).items()}  # fmt: skip
    sweep = ua_env.robustness_sweep(CONSTANT, PHYSICAL, levels=small, repeats=2)
    assert list(sweep.criteria) == list(CRITERIA)
    model = sweep.criteria["model"]
    nominal = model.levels == 1.0
    assert nominal.sum() == 1
    assert np.all(model.outcome[:, nominal] == ua_env.Outcome.COMPLETED)  # completes, off goal
    assert np.all(model.final_error[:, nominal] > PHYSICAL.goal_tolerance)
    assert sweep.scores == {name: 0.0 for name in CRITERIA}
    assert sweep.score == 0.0


def test_a_policy_replaying_the_plan_scores_as_the_plan_to_the_bit():
    def replay(observations, measured, interval):
        return np.full(len(observations), GOAL_PLAN[interval], dtype=np.int64)

    levels = {"delay": [0.0, 0.03], "torque_response": [0.3, 1.7], "velocity_noise": [0.5],
              "perturbation": [0.0, 0.01], "model": [0.8]}  # fmt: skip
    plan = ua_env.robustness_sweep(GOAL_PLAN, PHYSICAL, criteria=list(levels), levels=levels)
    policy = ua_env.robustness_sweep(replay, PHYSICAL, criteria=list(levels), levels=levels)
    assert (plan.mode, policy.mode) == ("open-loop", "closed-loop")
    for name in levels:
        a, b = plan.criteria[name], policy.criteria[name]
        assert np.array_equal(a.outcome, b.outcome), name
        assert np.array_equal(a.final_error, b.final_error), name


def test_the_model_criterion_varies_each_parameter_alone():
    sweep = ua_env.robustness_sweep(GOAL_PLAN, PHYSICAL, criteria=["model"],
                                    levels={"model": [0.75, 1.0]})  # fmt: skip
    model = sweep.criteria["model"]
    n = PHYSICAL.n_joints
    assert model.groups == tuple(f"{q}[{j}]" for q in ("masses", "lengths", "com", "inertias")
                                 for j in range(n))  # fmt: skip
    nominal = ua_env.simulate(PHYSICAL, GOAL_PLAN)
    # Factor 1 is the nominal arm for every parameter.
    np.testing.assert_array_equal(model.final_error[:, 1, 0], nominal.max_angle_error)
    assert len(set(model.final_error[:, 0, 0].tolist())) > n  # each parameter moves it


def test_seeds_repeat_and_differ():
    args = dict(criteria=["velocity_noise"], levels={"velocity_noise": [0.3]}, repeats=3)
    a = ua_env.robustness_sweep(GOAL_PLAN, PHYSICAL, **args)
    b = ua_env.robustness_sweep(GOAL_PLAN, PHYSICAL, **args)
    c = ua_env.robustness_sweep(GOAL_PLAN, PHYSICAL, seed=EVALUATION_SEED + 1, **args)
    assert a.seed == EVALUATION_SEED
    assert np.array_equal(a.criteria["velocity_noise"].final_error,
                          b.criteria["velocity_noise"].final_error)  # fmt: skip
    assert not np.array_equal(a.criteria["velocity_noise"].final_error,
                              c.criteria["velocity_noise"].final_error)  # fmt: skip


def test_the_default_draws_are_not_a_robust_solvers_default_training_draws():
    scenario = benchmark_scenario()
    training = RobustObjective().bind(scenario, 0).models  # a solver's default seed is 0
    assert EVALUATION_SEED in EVALUATION_SEEDS and 0 not in EVALUATION_SEEDS
    default = ua_env.evaluate_robustness(scenario, GOAL_PLAN, n_models=16)
    assert default.seed == EVALUATION_SEED
    evaluation = ua_env.sample_models(scenario, 16, EVALUATION_SEED)
    assert not set(evaluation.noise_seed.tolist()) & set(training.noise_seed.tolist())
    for coupling in evaluation.plant_coupling:
        same = np.all(np.isclose(training.plant_coupling, coupling), axis=(1, 2))
        assert not np.any(same)
    sweep_seeds = {sweep_seed(r) for r in range(5)}
    assert not sweep_seeds & set(training.noise_seed.tolist())


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: ua_env.robustness_sweep(GOAL_PLAN, "paper"), "physical plant"),
        (lambda: ua_env.robustness_sweep(GOAL_PLAN, PHYSICAL, criteria=["speed"]),
         "unknown criteria"),
        (lambda: ua_env.robustness_sweep(GOAL_PLAN, PHYSICAL, criteria="delay"), "criteria"),
        (lambda: ua_env.robustness_sweep(GOAL_PLAN, PHYSICAL, levels={"delay": [-0.01]}),
         "levels['delay']"),
        (lambda: ua_env.robustness_sweep(GOAL_PLAN, PHYSICAL, levels={"model": [0.0]}),
         "levels['model']"),
        (lambda: ua_env.robustness_sweep(GOAL_PLAN, PHYSICAL, levels={"delay": []}),
         "levels['delay']"),
        (lambda: ua_env.robustness_sweep(GOAL_PLAN, PHYSICAL, repeats={"delay": 0}),
         "repeats['delay']"),
        (lambda: ua_env.robustness_sweep(GOAL_PLAN, PHYSICAL, repeats={"noise": 2}),
         "unknown criteria"),
        (lambda: ua_env.robustness_sweep(GOAL_PLAN[:19], PHYSICAL), "plan"),
        (lambda: ua_env.robustness_sweep(GOAL_PLAN, PHYSICAL, seed=-1), "seed"),
        (lambda: ua_env.robustness_sweep(GOAL_PLAN, PHYSICAL, levels={"delay": [0.015]}),
         "delay"),
    ],
)
def test_bad_arguments_are_refused_in_one_line(call, message):
    with pytest.raises((ValueError, TypeError)) as info:
        call()
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def run_command(*argv):
    from optimizers.cli.robust_sweep import main

    try:
        return main(list(argv))
    except SystemExit as exit_:
        return exit_.code


def test_the_command_writes_the_table_and_the_figures_and_keeps_a_finished_sweep(tmp_path, capsys):
    out = tmp_path / "sweep"
    args = ("--scenario", "paper", "--plan", "goal=" + "".join(map(str, GOAL_PLAN)),
            "--plan", "".join(map(str, CONSTANT)), "--criteria", "delay", "--out", str(out))
    assert run_command(*args, "--quiet") == 0
    record = json.loads((out / "result.json").read_text())
    direct = ua_env.robustness_sweep(GOAL_PLAN, PHYSICAL, criteria=["delay"])
    assert record["sweeps"]["goal"]["score"] == direct.score
    assert record["sweeps"]["22222222222222222222"]["score"] == 0.0
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert len(rows) == 2 * direct.criteria["delay"].levels.size
    assert {p.name for p in out.glob("*.png")} == {"sweep-delay.png", "sweep-summary.png"}
    before = (out / "result.json").read_bytes()
    assert run_command(*args) == 2  # a finished sweep is kept
    assert "--force" in capsys.readouterr().err
    assert (out / "result.json").read_bytes() == before
    assert run_command(*args, "--force", "--quiet", "--no-figures") == 0


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (("--scenario", "paper"), "nothing to sweep"),
        (("--scenario", "nowhere", "--plan", "2" * 20), "--scenario"),
        (("--scenario", "paper", "--plan", "222"), "--plan"),
        (("--scenario", "paper", "--plan", "a=b"), "--plan"),
        (("--scenario", "paper", "--plan", "x=" + "2" * 20, "--plan", "x=" + "1" * 20),
         "share a label"),
        (("--scenario", "paper", "--plan", "2" * 20, "--criteria", "speed"), "--criteria"),
        (("--scenario", "paper", "--plan", "2" * 20, "--seed", "-3"), "--seed"),
        (("--scenario", "paper", "--best-known"), "--best-known needs --suite"),
        (("--suite", "ua-bench-v3", "--scenario", "paper", "--best-known"), "has no scenario"),
    ],
)
def test_the_command_refuses_bad_input_in_one_line(tmp_path, capsys, argv, message):
    assert run_command(*argv, "--out", str(tmp_path / "x")) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "x").exists()
