"""``python -m optimizers.cli.ppo_selection``: several training seeds on random layouts, the
model picked on validation layouts, the interval over seeds, and ``--set`` overrides of the
recipe. Real Stable-Baselines3 runs with tiny budgets."""

from __future__ import annotations

import json

import numpy as np
import pytest

from optimizers.solvers.ppo.settings import VALIDATION_LAYOUT_SEEDS, PPOSettings


def test_interval95_is_the_student_t_interval_clipped_to_its_bounds():
    from scipy import stats

    from optimizers.cli.ppo_selection import interval95

    values = [0.9, 0.96, 1.0]
    mean, low, high = interval95(values)
    expected = stats.t.interval(0.95, 2, loc=np.mean(values), scale=stats.sem(values))
    assert mean == pytest.approx(np.mean(values))
    assert (low, high) == pytest.approx(expected)
    assert interval95(values, (0.0, 1.0))[2] == 1.0
    assert np.isnan(interval95([0.5])[1])


def test_selection_rejects_bad_seed_lists():
    from optimizers.cli.ppo_selection import main

    for bad in ("0,x", "1,1", "-1"):
        with pytest.raises(SystemExit) as exc:
            main(["--seeds", bad])
        assert exc.value.code == 2


@pytest.mark.slow
def test_selection_in_processes_matches_one_process_and_picks_on_validation(tmp_path):
    from optimizers.cli.ppo_selection import select_over_seeds

    kwargs = {"total_timesteps": 1024, "heldout": 2, "numba_threads": 1}
    serial = select_over_seeds([0, 1], tmp_path / "serial", **kwargs)
    spawned = select_over_seeds([0, 1], tmp_path / "spawned", processes=2, **kwargs)
    timing = {"train_time_s"}
    for a, b in zip(serial["per_seed"], spawned["per_seed"], strict=True):
        assert {k: v for k, v in a.items() if k not in timing} == {
            k: v for k, v in b.items() if k not in timing
        }
    picked = min(spawned["per_seed"], key=lambda r: r["validation_mean_score"])
    assert spawned["picked_seed"] == picked["seed"]
    # the reported policy is the best evaluation's, and scoring the runs again repeats it
    assert {r["policy"] for r in spawned["per_seed"]} == {"best_model"}
    again = select_over_seeds([0, 1], tmp_path / "spawned", rescore=True, heldout=2)
    assert again["per_seed"] == spawned["per_seed"]
    assert (tmp_path / "spawned" / "seeds.csv").read_text().count("\n") == 3


def test_parse_override_reads_toml_values_and_names_bad_pairs():
    assert PPOSettings.parse_override("n_envs=32") == ("n_envs", 32)
    assert PPOSettings.parse_override("ent_coef = 2e-2") == ("ent_coef", 0.02)
    assert PPOSettings.parse_override("net_arch=[128, 128]") == ("net_arch", [128, 128])
    assert PPOSettings.parse_override("normalize=false") == ("normalize", False)
    assert PPOSettings.parse_override("vec_env=dummy") == ("vec_env", "dummy")
    assert PPOSettings.parse_override('vec_env="dummy"') == ("vec_env", "dummy")
    for bad, words in (("n_envs", "KEY=VALUE"), ("n_env=3", "unknown key 'n_env'"),
                       ("net_arch=[1,", "not valid TOML"), ("n_envs=", "KEY=VALUE")):
        with pytest.raises(ValueError, match=words):
            PPOSettings.parse_override(bad)


@pytest.mark.parametrize(
    ("override", "words"),
    [("n_env=32", "unknown key 'n_env'"), ("n_envs=0", "n_envs must be an integer >= 1"),
     ("normalize=yes", "normalize must be true or false"), ("n_steps=1.5", "n_steps"),
     ("ent_coef", "KEY=VALUE")],
)
def test_selection_rejects_a_bad_override_with_one_line(override, words, tmp_path, capsys):
    from optimizers.cli.ppo_selection import main

    with pytest.raises(SystemExit) as exc:
        main(["--set", override, "--out", str(tmp_path / "run")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err
    assert not (tmp_path / "run").exists()  # nothing trained


def test_selection_overrides_reach_the_trained_settings_and_the_summary(tmp_path, capsys):
    from optimizers.cli.ppo_selection import main

    out = tmp_path / "run"
    overrides = ["n_envs=3", "n_steps=16", "batch_size=16", "n_epochs=1", "n_eval_episodes=2",
                 "eval_freq=48", "checkpoint_freq=0", "net_arch=[8, 8]"]
    argv = ["--seeds", "0", "--timesteps", "48", "--heldout", "1", "--numba-threads", "1"]
    assert main(argv + [a for o in overrides for a in ("--set", o)] + ["--out", str(out)]) == 0
    expected = dict(PPOSettings.parse_override(o) for o in overrides)
    trained = json.loads((out / "seed0" / "config.json").read_text())["hyperparams"]
    assert {k: trained[k] for k in expected} == expected
    summary = json.loads((out / "summary.json").read_text())
    assert summary["overrides"] == expected
    assert summary["settings"] == trained
    # the validation set follows the overridden n_eval_episodes: its first two layouts
    assert summary["validation_layouts"] == list(VALIDATION_LAYOUT_SEEDS[:2]) == [20_000, 20_002]
    assert summary["heldout_set"] == "HELDOUT_LAYOUT_SEEDS_V2[:1]"
    assert summary["timesteps_per_seed"] == 48
    assert "overrides of the table" in capsys.readouterr().out
    # success is the goal reached; completion (no failure) is reported beside it, from the
    # held-out rows the run keeps
    import csv

    from ua_env.rollouts.robustness import wilson_interval

    with open(out / "seed0" / "heldout_rows.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    seed = summary["per_seed"][0]
    reached = sum(r["reached_goal"] == "True" for r in rows)
    assert len(rows) == 1 and seed["heldout_reached_goal"] == reached
    assert seed["heldout_success_rate"] == reached / len(rows)
    assert seed["heldout_completion_rate"] == sum(r["outcome"] == "completed" for r in rows)
    assert summary["heldout_pooled_success_wilson95"] == pytest.approx(
        list(wilson_interval(reached, 1)))
    assert summary["over_seeds"]["heldout_completion_rate"]["seeds"] == 1
