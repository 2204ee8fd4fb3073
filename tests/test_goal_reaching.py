"""Success means reaching the goal (docs/outcomes.md, "Reaching the goal").

A rollout succeeds when it completes and ends within the scenario's ``goal_tolerance`` of
the goal; a completed rollout farther away is no success, and its score lies in the band
between every goal-reaching rollout and every failure. Checked on the engines (simulate,
the batch engine, the scalar env, both vector envs) and on evaluate_robustness, against
each other and against the bands' bounds.
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

import ua_env
from ua_env import evaluate_robustness, load_scenario, simulate, simulate_batch
from ua_env.envs.sb3_vec_env import UnderactuatedAvoidVecEnv
from ua_env.physics.model import model_for
from ua_env.physics.outcome import Outcome, final_errors, reaches_goal
from ua_env.scenarios.scenario import ScenarioError

#: The certified optimum of the paper scenario (README, `make run`): it ends 0.0058 rad off.
OPTIMUM = [2, 2, 2, 1, 2, 0, 2, 2, 1, 0, 1, 0, 2, 0, 1, 2, 0, 1, 2, 1]
#: PSC 2 held throughout: it completes, far from the goal.
CONSTANT = [2] * 20


def _bands(scenario):
    model = model_for(scenario)[1]
    return model.n_steps * model.step_cost_bound, model.step_cost_bound


def test_the_default_tolerance_counts_the_papers_result_and_is_written_to_toml(tmp_path):
    paper = load_scenario("paper")
    assert paper.goal_tolerance == 0.05 > 0.042  # the paper's reported final error
    table = paper.to_dict()
    assert table["goal_tolerance"] == 0.05
    path = ua_env.save_scenario(dataclasses.replace(paper, goal_tolerance=0.2), tmp_path / "s.toml")
    assert load_scenario(path).goal_tolerance == 0.2
    assert dataclasses.replace(paper, goal_tolerance=math.inf).goal_tolerance == math.inf


@pytest.mark.parametrize("bad", [0, -0.1, math.nan, "0.05", True, None])
def test_a_bad_tolerance_is_refused_with_its_name(bad):
    with pytest.raises(ScenarioError, match="goal_tolerance"):
        dataclasses.replace(load_scenario("paper"), goal_tolerance=bad)


def test_the_certified_optimum_reaches_the_goal_and_scores_its_energy():
    result = simulate("paper", OPTIMUM)
    assert result.completed and result.reached_goal
    assert result.max_angle_error == pytest.approx(0.0058, abs=1e-4)
    assert result.score == result.energy
    assert "goal            reached" in result.summary()


def test_a_plan_that_completes_far_from_the_goal_is_no_success():
    result = simulate("paper", CONSTANT)
    assert result.completed and not result.reached_goal
    assert result.max_angle_error > 0.05
    nc, c = _bands(result.scenario)
    assert nc <= result.score < nc + c
    tolerance = 0.05
    assert result.score == pytest.approx(nc + c * (1 - tolerance / result.max_angle_error))
    assert result.to_dict()["reached_goal"] is False
    # With an infinite tolerance every completed rollout counts, as before 2026-12.
    lenient = dataclasses.replace(result.scenario, goal_tolerance=math.inf)
    again = simulate(lenient, CONSTANT)
    assert again.reached_goal and again.score == again.energy == result.energy


def test_the_three_bands_order_every_rollout():
    rng = np.random.default_rng(0)
    sequences = np.vstack([rng.integers(0, 3, (3000, 20)), [OPTIMUM, CONSTANT]])
    batch = simulate_batch("paper", sequences)
    nc, c = _bands("paper")
    reached, completed = batch.reached_goal, batch.completed
    missed, failed = completed & ~reached, ~completed
    assert reached.any() and missed.any() and failed.any()
    assert batch.score[reached].max() <= nc <= batch.score[missed].min()
    assert batch.score[missed].max() < nc + c <= batch.score[failed].min()
    # Misses rank by how far they end from the goal.
    order = np.argsort(batch.score[missed])
    assert np.all(np.diff(batch.final_error[missed][order]) >= 0)
    assert np.array_equal(reached, reaches_goal(batch.outcome, batch.final_error, 0.05))
    assert np.array_equal(batch.final_error, final_errors(batch.final_state, (1.0,) * 6, 3))


def test_the_batch_engine_agrees_with_simulate_to_the_bit():
    rng = np.random.default_rng(1)
    sequences = np.vstack([rng.integers(0, 3, (40, 20)), [OPTIMUM, CONSTANT]])
    batch = simulate_batch("paper", sequences)
    for b, sequence in enumerate(sequences):
        one = simulate("paper", sequence)
        assert batch.score[b] == one.score
        assert batch.final_error[b] == one.max_angle_error
        assert bool(batch.reached_goal[b]) is one.reached_goal


def _play(env, sequence):
    env.reset(seed=0)
    total = 0.0
    for action in sequence:
        _, reward, terminated, truncated, info = env.step(action)
        total += reward
        if terminated or truncated:
            return total, info
    raise AssertionError("the episode did not end")


@pytest.mark.parametrize(("sequence", "success"), [(OPTIMUM, True), (CONSTANT, False)])
def test_the_env_calls_success_reaching_the_goal_and_returns_minus_the_score(sequence, success):
    env = gym.make("UnderactuatedAvoid-v0")
    total, info = _play(env, sequence)
    result = simulate("paper", sequence)
    assert info["outcome"] == "completed"
    assert info["is_success"] is success
    assert info["final_error"] == result.max_angle_error
    assert info["score"] == result.score
    assert total == pytest.approx(-result.score, rel=1e-12)


def test_the_vector_envs_report_the_same_success_per_row():
    sequences = np.array([OPTIMUM, CONSTANT, OPTIMUM, CONSTANT])
    venv = gym.make_vec("UnderactuatedAvoid-v0", num_envs=4)
    venv.reset(seed=0)
    for j in range(20):
        _, _, terminated, _, infos = venv.step(sequences[:, j])
    assert terminated.all()
    assert infos["is_success"].tolist() == [True, False, True, False]
    assert infos["_is_success"].all()
    sb3 = UnderactuatedAvoidVecEnv(num_envs=4)
    sb3.reset()
    for j in range(20):
        sb3.step_async(sequences[:, j])
        _, _, dones, sb3_infos = sb3.step_wait()
    assert dones.all()
    assert [i["is_success"] for i in sb3_infos] == [True, False, True, False]
    assert [i["final_error"] for i in sb3_infos] == infos["final_error"].tolist()


def test_evaluate_robustness_counts_successes_and_completions_apart():
    report = evaluate_robustness("paper", CONSTANT, n_models=3)
    assert report.completions == 3 and report.successes == 0 and report.success_rate == 0.0
    assert report.to_dict()["goal_tolerance"] == 0.05
    good = evaluate_robustness("paper", OPTIMUM, n_models=3)
    assert good.successes == int(np.sum(good.reached_goal)) <= good.completions
    assert np.array_equal(
        good.reached_goal, (good.outcome == Outcome.COMPLETED) & (good.final_error <= 0.05)
    )
