"""SAC on the torque env (optimizers.solvers.sac, the command optimizers.cli.sac): short runs
with the real Stable-Baselines3 SAC on the paper torque task (its selection and its
independent replay) and on random layouts (the env's checkers, the selection on validation
layouts, the held-out figures, and no held-out or validation layout among those trained on)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from optimizers.cli.sac import main
from optimizers.common.torque_layouts import TorqueLayoutEnv
from optimizers.solvers.ppo.settings import VALIDATION_LAYOUT_SEEDS
from optimizers.solvers.sac import (
    SACSettings,
    layout_training_env,
    play_deterministic,
    play_layouts,
    train_sac,
)
from ua_env.rollouts.robustness import wilson_interval
from ua_env.rollouts.torques import simulate_torques
from ua_env.scenarios.layouts import (
    HELDOUT_LAYOUT_SEEDS_V1,
    HELDOUT_LAYOUT_SEEDS_V2,
    seeded_layout,
)
from ua_env.scenarios.scenario import load_scenario
from ua_env.scenarios.torque_task import TORQUE_LIMITS

#: A few hundred steps: 2 envs, updates from step 100 on, an evaluation every 100 steps.
TINY = SACSettings(n_envs=2, learning_starts=100, batch_size=32, buffer_size=2_000,
                   net_arch=(32, 32), eval_freq=100)  # fmt: skip


@pytest.fixture(scope="module")
def run():
    return train_sac(300, seed=0, settings=TINY)


def test_a_short_run_trains_and_keeps_the_best_evaluation(run):
    model, curve = run["model"], run["curve"]
    assert model.num_timesteps == 300 and model._n_updates > 0
    assert [row["timesteps"] for row in curve] == [100, 200, 300]
    best = min(curve, key=lambda row: row["score"])
    assert run["best_timesteps"] == best["timesteps"]
    # the kept policy is the best evaluation's: replayed again it scores the same
    assert run["result"].score == pytest.approx(best["score"], rel=1e-12)
    actions = run["actions"]
    assert actions.shape == (200, 2)
    assert np.all(np.abs(actions) <= np.float32(TORQUE_LIMITS) + 1e-6)


def test_the_reported_result_is_simulate_torques_of_the_policy(run):
    result, actions = play_deterministic(run["model"])
    held = np.repeat(actions, 5, axis=0)
    replay = simulate_torques(result.scenario, np.clip(held, -np.array(TORQUE_LIMITS),
                                                       np.array(TORQUE_LIMITS)))  # fmt: skip
    assert replay.score == result.score and replay.outcome == result.outcome


def test_a_run_repeats_with_its_seed(run):
    again = train_sac(300, seed=0, settings=TINY)
    assert [r["score"] for r in again["curve"]] == [r["score"] for r in run["curve"]]


def test_the_command_writes_its_run_and_refuses_a_finished_one(tmp_path, capsys):
    out = tmp_path / "sac"
    args = ["--timesteps", "120", "--eval-freq", "60", "--learning-starts", "50",
            "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    summary = json.loads((out / "result.json").read_text())
    assert summary["timesteps"] == 120 and summary["best"]["outcome"] in (
        "completed", "collision", "diverged")  # fmt: skip
    assert (out / "best_policy.pt").is_file() and (out / "eval_curve.csv").is_file()
    capsys.readouterr()
    bad_args = [(args, "holds a finished run"),
                (["--timesteps", "0", "--out", str(out)], "positive integer"),
                (["--layouts", "--validation", "101", "--out", str(out)],
                 "--validation is at most 100")]  # fmt: skip
    for bad, message in bad_args:
        with pytest.raises(SystemExit) as exit_info:
            main(bad)
        assert exit_info.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err


def test_the_random_layout_torque_env_passes_the_checkers():
    gym_check_env(TorqueLayoutEnv(), skip_render_check=True)
    sb3_check_env(TorqueLayoutEnv(), warn=True)


def test_no_training_layout_is_a_held_out_or_validation_layout():
    paper = load_scenario("paper")
    reserved = {seeded_layout(paper, s).obstacles
                for s in {*HELDOUT_LAYOUT_SEEDS_V1, *HELDOUT_LAYOUT_SEEDS_V2,
                          *VALIDATION_LAYOUT_SEEDS}}  # fmt: skip
    venv = layout_training_env(TINY)
    venv.seed(0)
    venv.reset()
    trained = [env.scenario.obstacles for env in venv.envs]
    zero = np.zeros((venv.num_envs, 2), dtype=np.float32)
    for _ in range(3 * 200):  # three episodes of each env, through SB3's autoreset
        _, _, dones, _ = venv.step(zero)
        ended = [env for env, done in zip(venv.envs, dones, strict=True) if done]
        trained += [env.scenario.obstacles for env in ended]
    assert len(trained) >= 4 * venv.num_envs and len(set(trained)) == len(trained)
    assert not reserved & set(trained)
    # the check sees a reserved layout when one is played
    named = venv.envs[0]
    named.reset(options={"layout_seed": HELDOUT_LAYOUT_SEEDS_V2[0]})
    assert named.scenario.obstacles in reserved


@pytest.fixture(scope="module")
def layout_run():
    return train_sac(300, seed=0, validation=VALIDATION_LAYOUT_SEEDS[:2], settings=TINY)


def test_a_layout_run_keeps_its_best_validation_policy(layout_run):
    curve = layout_run["curve"]
    assert [row["timesteps"] for row in curve] == [100, 200, 300]
    assert layout_run["result"] is None and layout_run["model"]._n_updates > 0
    best = min(curve, key=lambda row: row["mean_score"])
    assert layout_run["best_timesteps"] == best["timesteps"]
    rows = play_layouts(layout_run["model"], VALIDATION_LAYOUT_SEEDS[:2], TINY)
    assert [r["layout_seed"] for r in rows] == list(VALIDATION_LAYOUT_SEEDS[:2])
    assert np.mean([r["score"] for r in rows]) == pytest.approx(best["mean_score"], rel=1e-12)
    assert sum(r["reached_goal"] for r in rows) == best["reached_goal"]


def test_the_layout_command_scores_held_out_layouts_once(tmp_path):
    out = tmp_path / "sac-layouts"
    args = ["--layouts", "--validation", "2", "--heldout", "3", "--timesteps", "200",
            "--eval-freq", "100", "--learning-starts", "50", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    summary = json.loads((out / "result.json").read_text())
    assert summary["task"] == "random layouts"
    assert summary["validation_layouts"] == list(VALIDATION_LAYOUT_SEEDS[:2])
    held = summary["heldout"]
    assert [r["layout_seed"] for r in held["rows"]] == list(HELDOUT_LAYOUT_SEEDS_V2[:3])
    reached = sum(r["reached_goal"] for r in held["rows"])
    assert held["layouts"] == 3 and held["reached_goal"] == reached
    assert held["success_wilson_95"] == pytest.approx(list(wilson_interval(reached, 3)))
    completed = sum(r["outcome"] == "completed" for r in held["rows"])
    assert held["completion_rate"] == pytest.approx(completed / 3)
    assert (held["energy_over_receding"] is None) == (held["energy_layouts"] == 0)
    with open(out / "eval_curve.csv", newline="") as handle:
        curve = list(csv.DictReader(handle))
    assert [int(r["timesteps"]) for r in curve] == [100, 200]
    assert summary["validation_best"]["timesteps"] == summary["best_timesteps"]
