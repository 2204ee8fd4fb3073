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
