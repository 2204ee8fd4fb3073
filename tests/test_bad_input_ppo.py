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


# -- the seed selection: its --out, its lock, --rescore, and no NaN in summary.json ----------

TINY_SELECTION = ["--seeds", "0", "--timesteps", "48", "--heldout", "1", "--numba-threads", "1",
                  *[a for o in ("n_envs=3", "n_steps=16", "batch_size=16", "n_epochs=1",
                                "n_eval_episodes=2", "eval_freq=48", "checkpoint_freq=0",
                                "net_arch=[8, 8]") for a in ("--set", o)]]  # fmt: skip


def _tree(folder) -> dict:
    """Every file under ``folder`` and its bytes (the lock file aside)."""
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != ".lock"}  # fmt: skip


@pytest.fixture(scope="module")
def one_seed_selection(tmp_path_factory):
    """A finished selection of one seed (a tiny run) and what it printed."""
    pytest.importorskip("sb3_contrib")
    import contextlib
    import io

    from optimizers.cli.ppo_selection import main

    out = tmp_path_factory.mktemp("selection") / "sel"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main([*TINY_SELECTION, "--out", str(out)]) == 0
    return out, printed.getvalue()


def test_one_seed_writes_undefined_intervals_as_null_with_a_note(one_seed_selection):
    from ua_env.io.text_input import parse_json

    out, printed = one_seed_selection
    summary = parse_json((out / "summary.json").read_text(), "summary.json")  # strict: no NaN
    for key, figure in summary["over_seeds"].items():
        assert figure["seeds"] == 1 and isinstance(figure["mean"], float), key
        assert figure["low95"] is None and figure["high95"] is None, key
        assert "at least two seeds" in figure["note"]
    assert "[95% n/a, n/a]" in printed


FINISHED_CASES = [([], ["holds a finished run", "summary.json", "--force"]),
                  (["--resume", "--timesteps", "96"], ["--resume", "no checkpoint", "--rescore"])]


@pytest.mark.parametrize(("extra", "words"), FINISHED_CASES, ids=["fresh", "resume"])
def test_a_finished_selection_is_not_replaced(one_seed_selection, capsys, extra, words):
    """A fresh selection, or a --resume of runs that left no checkpoint (train() would start
    them over), into a finished selection: refused, every file as it was."""
    from optimizers.cli.ppo_selection import main

    out, _ = one_seed_selection
    before = _tree(out)
    exits_2(main, [*TINY_SELECTION, "--out", str(out), *extra])
    one_line_error(capsys, 2, *words)
    assert _tree(out) == before


def test_a_second_selection_on_a_locked_out_stops_at_once(tmp_path, capsys):
    import fcntl

    from optimizers.cli.ppo_selection import main

    out = tmp_path / "shared"
    out.mkdir()
    with open(out / ".lock", "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        handle.write("4242\n")
        handle.flush()
        exits_2(main, [*TINY_SELECTION, "--out", str(out)])
    one_line_error(capsys, 2, "in use by another run", "4242")
    assert sorted(p.name for p in out.iterdir()) == [".lock"]  # nothing trained or written


def _broken_run(out, case: str) -> None:
    """``out/seed0``: a copy of a finished run (``out/../source``), broken as ``case`` says."""
    import shutil

    run = out / "seed0"
    shutil.copytree(out.parent / "source", run)
    if case == "weights not torch":
        (run / "best_model.pt").write_bytes(b"not a tensor file")
    elif case == "no eval curve":
        (run / "eval_curve.csv").unlink()
    elif case == "empty eval curve":
        (run / "eval_curve.csv").write_text("timesteps,wall_time_s\n")
    elif case == "eval curve of text":
        (run / "eval_curve.csv").write_text("timesteps,wall_time_s\nabc,1\n")


RESCORE_CASES = [
    ("missing folder", None, "not a folder of finished runs"),
    ("empty folder", "", "best_model.pt is missing"),
    ("weights not torch", "weights not torch", "not a torch tensor file"),
    ("no eval curve", "no eval curve", "eval_curve.csv is missing"),
    ("empty eval curve", "empty eval curve", "no evaluation row"),
    ("eval curve of text", "eval curve of text", "has no timesteps"),
]


@pytest.mark.parametrize(("name", "case", "words"), RESCORE_CASES,
                         ids=[c[0] for c in RESCORE_CASES])  # fmt: skip
def test_rescore_of_an_empty_or_broken_folder_is_one_line(one_seed_selection, tmp_path,
                                                          capsys, name, case, words):  # fmt: skip
    import shutil

    from optimizers.cli.ppo_selection import main

    shutil.copytree(one_seed_selection[0] / "seed0", tmp_path / "source")
    out = tmp_path / "out"
    if case is not None:
        out.mkdir()
        if case:
            _broken_run(out, case)
    exits_2(main, [*TINY_SELECTION, "--rescore", "--out", str(out)])
    one_line_error(capsys, 2, "--rescore", words)
    assert not (out / "summary.json").exists()


def test_selection_out_a_file_is_one_line(tmp_path, capsys):
    from optimizers.cli.ppo_selection import main

    target = tmp_path / "afile"
    target.write_text("keep me")
    exits_2(main, [*TINY_SELECTION, "--out", str(target)])
    one_line_error(capsys, 2, "--out", "not a directory")
    exits_2(main, [*TINY_SELECTION, "--rescore", "--out", str(target)])
    one_line_error(capsys, 2, "--rescore")
    assert target.read_text() == "keep me"
