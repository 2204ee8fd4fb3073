"""Bad input, the rest of issue 29's list: worker caps of the commands, PPO's saved files
(normaliser, sidecar and checkpoint fields, demonstrations), the policy's observation
size, the seed selection's output folder and summary, and SB3's log folders. Each case is
one line naming the problem (exit 2 for the commands), and nothing finished is lost."""

from __future__ import annotations

import os

import pytest
from helpers_bad_files import LB_TINY, exits_2, one_line_error

from optimizers.cli.args import MAX_CLUSTER_WORKERS, max_processes

# -- caps on --workers and --jobs, before any work ------------------------------------------


@pytest.mark.parametrize("count", [max_processes() + 1, 100_000, 10**30])
def test_ua_leaderboard_caps_its_local_workers(tmp_path, capsys, count):
    from optimizers.cli.leaderboard import main

    out = tmp_path / "lb"
    exits_2(main, [*LB_TINY[:-3], "--workers", str(count), "--quiet", "--out", str(out)])
    one_line_error(capsys, 2, "--workers", f"at most {max_processes()}", "per CPU")
    assert not out.exists()  # refused before the folder was made


def test_ua_leaderboard_caps_a_ray_clusters_workers(tmp_path, capsys):
    pytest.importorskip("ray")
    from optimizers.cli.leaderboard import main

    argv = [*LB_TINY[:-3], "--backend", "ray", "--address", "127.0.0.1:1", "--workers",
            str(MAX_CLUSTER_WORKERS + 1), "--quiet", "--out", str(tmp_path / "lb")]  # fmt: skip
    exits_2(main, argv)
    one_line_error(capsys, 2, "--workers", f"at most {MAX_CLUSTER_WORKERS}", "Ray cluster")


@pytest.mark.parametrize("module", ["ppo_selection", "plan_demonstrations"])
@pytest.mark.parametrize("count", [max_processes() + 1, 10**6])
def test_jobs_of_the_ppo_commands_are_capped(tmp_path, capsys, module, count):
    import importlib

    main = importlib.import_module(f"optimizers.cli.{module}").main
    extra = ["--layouts", "40000:2"] if module == "plan_demonstrations" else []
    exits_2(main, [*extra, "--jobs", str(count), "--out", str(tmp_path / "o")])
    one_line_error(capsys, 2, "--jobs", f"at most {max_processes()}")
    assert not (tmp_path / "o").exists()


def test_the_caps_keep_every_count_up_to_them():
    from optimizers.cli.args import process_count, too_many_workers

    assert process_count(str(max_processes())) == max_processes() == 4 * (os.cpu_count() or 1)
    assert too_many_workers(MAX_CLUSTER_WORKERS, cluster=True) is None
    assert too_many_workers(MAX_CLUSTER_WORKERS + 1, cluster=True) is not None


# -- SB3 writes nothing outside the output folder ------------------------------------------


@pytest.fixture
def temp_dir(tmp_path, monkeypatch):
    """An empty temp dir of the test's own, where SB3 makes its default log folders."""
    import tempfile

    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    return folder


def sb3_folders(folder):
    """SB3's log folders in ``folder`` (torch keeps a cache of its own in a temp dir)."""
    return [p for p in folder.iterdir() if p.name.startswith("SB3-")]


TINY_PPO = {"n_envs": 2, "n_steps": 16, "batch_size": 32, "n_epochs": 1}


def _bare_model():
    from sb3_contrib import MaskablePPO

    from ua_env.envs.sb3_vec_env import UnderactuatedAvoidVecEnv

    venv = UnderactuatedAvoidVecEnv(num_envs=2, reward_scale=1e-9)
    return MaskablePPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0)


def test_a_bare_sb3_learn_leaves_a_folder_in_the_temp_dir(temp_dir):
    """The control: SB3's own default (so the tests below can fail)."""
    pytest.importorskip("sb3_contrib")
    _bare_model().learn(total_timesteps=32)
    assert len(sb3_folders(temp_dir)) == 1


def test_learn_through_our_code_leaves_nothing_in_the_temp_dir(temp_dir, tmp_path):
    pytest.importorskip("sb3_contrib")
    from optimizers.solvers.ppo import load_hyperparams, train, without_log_folder

    without_log_folder(_bare_model()).learn(total_timesteps=32)
    settings = load_hyperparams("UnderactuatedAvoid-v0", **TINY_PPO, eval_freq=0,
                                checkpoint_freq=0)  # fmt: skip
    train(settings=settings, total_timesteps=32)  # no out: keeps nothing
    train(settings=settings, total_timesteps=32, out=tmp_path / "run")
    assert sb3_folders(temp_dir) == []
    assert (tmp_path / "run" / "model.pt").is_file()
