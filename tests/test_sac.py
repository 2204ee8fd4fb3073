"""SAC on the torque env (optimizers.cli.sac): a short run with the real Stable-Baselines3 SAC
on the torque env's SB3 VecEnv, its selection and its independent replay."""

from __future__ import annotations

import json

import numpy as np
import pytest

from optimizers.cli.sac import SACSettings, main, play_deterministic, train_sac
from ua_env.rollouts.torques import simulate_torques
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
                (["--timesteps", "0", "--out", str(out)], "positive integer")]  # fmt: skip
    for bad, message in bad_args:
        with pytest.raises(SystemExit) as exit_info:
            main(bad)
        assert exit_info.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
