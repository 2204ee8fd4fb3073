"""``ua-train-ga`` / ``train_ga.py``: the files a run writes, and its argument checks."""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers_solvers import REPO_ROOT, read_logbook, read_result, run_train_ga

from optimizers.cli.train_ga import main, parse_args
from optimizers.solvers.ga import LOGBOOK_HEADER, PAPER_SETTINGS, GeneticAlgorithm
from ua_env import Outcome, Scenario, load_scenario, simulate

PAPER = load_scenario("paper")
TINY = ("--pop", "10", "--gens", "3", "--quiet")
FIGURES = ("joint_angles.png", "motion.png", "convergence.png")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A real ``ua-train-ga`` process with a tiny budget."""
    out = tmp_path_factory.mktemp("tiny") / "run"
    done = run_train_ga(*TINY, "--no-figures", "--seed", "1", "--out", str(out))
    return done, out


def test_cli_exits_0_quietly(tiny_run):
    done, out = tiny_run
    assert done.returncode == 0, done.stderr
    assert done.stdout == ""
    assert {"result.json", "logbook.csv", "trajectory.csv"} <= {p.name for p in out.iterdir()}
    assert not list(out.glob("*.png"))  # --no-figures


def test_result_json(tiny_run):
    _, out = tiny_run
    text = (out / "result.json").read_text(encoding="utf-8")
    data = json.loads(text)  # valid JSON ...
    assert "NaN" not in text and "Infinity" not in text  # ... strict JSON
    best = data["best"]
    assert len(best["sequence"]) == PAPER.n_intervals
    assert all(isinstance(c, int) and 0 <= c < 3 for c in best["sequence"])
    assert best["outcome"] in {o.label for o in Outcome}
    assert isinstance(best["energy"], float) and best["energy"] > 0
    assert len(best["final_state"]) == 2 * PAPER.n_joints
    assert best["min_clearance"] is None or isinstance(best["min_clearance"], float)
    assert best["virtual_force"] is True and data["virtual_force"] is True
    assert isinstance(data["evaluations"], int) and 10 <= data["evaluations"] <= 10 * 4
    assert data["wall_time_s"] > 0
    assert data["seed"] == 1 and data["solver"] == "ga"
    assert data["settings"]["population"] == 10 and data["settings"]["generations"] == 3
    assert {"python", "numpy", "numba", "deap", "ua-env"} <= set(data["versions"])
    # The scenario block rebuilds the exact problem.
    assert Scenario.from_dict(data["scenario"]) == PAPER
    assert data["scenario_name"] == "paper"
    # The recorded best is what replaying its sequence gives.
    replay = simulate(PAPER, best["sequence"])
    assert best["outcome"] == replay.outcome.label
    assert best["energy"] == replay.energy and best["score"] == replay.score
    assert best["final_state"] == replay.final_state.tolist()
    assert best["steps"] == replay.steps
    if math.isfinite(replay.min_clearance):
        assert best["min_clearance"] == replay.min_clearance
    # The history ends at the best score.
    assert data["history"][-1] == [data["evaluations"], best["score"]]


def test_logbook_csv(tiny_run):
    _, out = tiny_run
    with open(out / "logbook.csv", newline="", encoding="utf-8") as handle:
        header = next(csv.reader(handle))
    assert header == LOGBOOK_HEADER
    rows = read_logbook(out)
    assert [int(r["gen"]) for r in rows] == [0, 1, 2, 3]
    evaluations = [int(r["evaluations"]) for r in rows]
    best = [float(r["best"]) for r in rows]
    assert evaluations[0] == 10
    assert evaluations == sorted(evaluations)
    assert best == sorted(best, reverse=True)  # elitism: the best never gets worse
    for r in rows:
        assert float(r["best"]) <= float(r["median"]) <= float(r["worst"])
        assert float(r["best"]) <= float(r["mean"]) <= float(r["worst"])
    assert evaluations[-1] == read_result(out)["evaluations"]
    assert best[-1] == read_result(out)["best"]["score"]


def test_trajectory_csv(tiny_run):
    _, out = tiny_run
    best = read_result(out)["best"]
    with open(out / "trajectory.csv", newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    n = PAPER.n_joints
    columns = ["t", *(f"q{i}" for i in range(n)), *(f"qdot{i}" for i in range(n)),
               "clearance", "psc", *(f"torque{a}" for a in PAPER.arm.active)]  # fmt: skip
    assert list(rows[0]) == columns
    assert len(rows) == best["steps"] + 1
    if best["outcome"] == "completed":
        assert len(rows) == PAPER.n_steps + 1
    state = [c for c in columns if c.startswith("q")]
    assert [float(rows[0][c]) for c in state] == list(PAPER.start)
    assert [float(rows[-1][c]) for c in state] == best["final_state"]
    assert float(rows[-1]["t"]) == pytest.approx(best["steps"] * PAPER.time_step)
    # The PSC column is the sequence, each gene held for one switching interval.
    per = PAPER.steps_per_interval
    expected = np.repeat(best["sequence"], per)[: best["steps"]]
    assert [int(r["psc"]) for r in rows[:-1]] == expected.tolist()
    assert rows[-1]["psc"] == ""


def test_no_virtual_force_is_recorded(tmp_path):
    out = tmp_path / "ctm"
    assert main([*TINY, "--no-figures", "--no-virtual-force", "--out", str(out)]) == 0
    data = read_result(out)
    assert data["virtual_force"] is False and data["best"]["virtual_force"] is False
    replay = simulate(PAPER, data["best"]["sequence"], virtual_force=False)
    assert data["best"]["energy"] == replay.energy
    assert data["best"]["outcome"] == replay.outcome.label


def test_default_output_folder():
    assert parse_args([]).out == Path("runs") / "ga-paper-seed0"
    assert parse_args(["--no-virtual-force", "--seed", "4"]).out == Path("runs/ga-paper-ctm-seed4")


def test_figures_and_summary(tmp_path, capsys):
    if importlib.util.find_spec("ua_env.viz.plotting") is None:
        pytest.skip("ua_env.viz.plotting is not written yet: no figures to check")
    out = tmp_path / "fig"
    assert main(["--pop", "10", "--gens", "2", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "evaluations" in printed and "result.json" in printed
    import matplotlib.image

    for name in FIGURES:
        path = out / name
        assert path.is_file(), f"{name} missing"
        assert path.read_bytes()[:8] == PNG_MAGIC, f"{name} is not a PNG"
        image = matplotlib.image.imread(path)
        assert image.shape[0] > 100 and image.shape[1] > 100
        assert np.ptp(image) > 0, f"{name} is blank"
        assert name in printed


# -- bad arguments: exit code 2 and a message naming the problem -----------------------


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--scenario", "no-such-scenario"], ["--scenario", "no-such-scenario"]),
        (["--scenario", "missing.toml"], ["--scenario", "missing.toml", "does not exist"]),
        (["--pop", "0"], ["--pop", "positive integer", "0"]),
        (["--pop", "-3"], ["--pop", "positive integer", "-3"]),
        (["--pop", "1"], ["--pop", "at least 3"]),
        (["--pop", "2"], ["--pop", "at least 3", "elites", "got 2"]),
        (["--pop", "100000000000"], ["--pop", "at most 100,000"]),
        (["--pop", "1e11"], ["--pop", "'1e11'"]),
        (["--gens", "10000000"], ["--gens", "at most 1,000,000"]),
        (["--pop", "ten"], ["--pop", "'ten'"]),
        (["--gens", "2.5"], ["--gens", "'2.5'"]),
        (["--gens", "0"], ["--gens", "positive integer"]),
        (["--seed", "-1"], ["--seed", "non-negative", "-1"]),
        (["--seed", "x"], ["--seed", "'x'"]),
        (["--checkpoint-every", "0"], ["--checkpoint-every", "positive integer"]),
        (["--bogus"], ["--bogus"]),
    ],
)
def test_bad_arguments_exit_2(argv, words, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "usage: ua-train-ga" in err
    for word in words:
        assert word in err, f"{word!r} not in {err!r}"


def test_out_pointing_to_a_file_exits_2(tmp_path, capsys):
    target = tmp_path / "result.txt"
    target.write_text("not a folder")
    with pytest.raises(SystemExit) as info:
        main(["--out", str(target)])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "--out" in err and str(target) in err and "not a directory" in err
    assert target.read_text() == "not a folder"


def test_malformed_scenario_file_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nhorizon = = 3\n')
    with pytest.raises(SystemExit) as info:
        main(["--scenario", str(bad)])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "--scenario" in err and "not valid TOML" in err


def test_resume_with_other_arguments_exits_2(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*TINY, "--no-figures", "--checkpoint-every", "1", "--out", str(out)]) == 0
    result = (out / "result.json").read_bytes()
    for changed in (["--pop", "12"], ["--seed", "5"], ["--no-virtual-force"]):
        args = [*TINY, "--no-figures", "--checkpoint-every", "1", "--out", str(out), "--resume"]
        with pytest.raises(SystemExit) as info:
            main([*args, *changed])
        assert info.value.code == 2
        err = capsys.readouterr().err
        assert "--resume" in err and "checkpoint" in err
        assert (out / "result.json").read_bytes() == result  # nothing overwritten


class _Stop(Exception):
    pass


@pytest.mark.parametrize("failed_prefixes", [False, True])
def test_resume_goes_on_with_the_failed_prefixes_the_run_began_with(tmp_path, failed_prefixes):
    """No option sets ``failed_prefixes``; a fresh run takes the GA's default (on since
    2026-12-24). A run interrupted before that, its checkpoint written with the setting off,
    resumes off, and one written on resumes on: each ends as its uninterrupted run, whose
    evaluation counts differ (a known failure costs none)."""
    out = tmp_path / "run"
    settings = PAPER_SETTINGS | {"population": 20, "generations": 12,
                                 "failed_prefixes": failed_prefixes}  # fmt: skip

    def stop_at_8(row):
        if row["gen"] == 8:
            raise _Stop

    interrupted = GeneticAlgorithm(**settings, checkpoint_path=out / "checkpoint.json",
                                   checkpoint_every=3, on_generation=stop_at_8)  # fmt: skip
    with pytest.raises(_Stop):
        interrupted.solve(PAPER, seed=2)
    args = ["--pop", "20", "--gens", "12", "--seed", "2", "--quiet", "--no-figures",
            "--checkpoint-every", "3", "--out", str(out)]  # fmt: skip
    assert main([*args, "--resume"]) == 0
    resumed = read_result(out)
    uninterrupted = {flag: GeneticAlgorithm(**settings | {"failed_prefixes": flag}).solve(
        PAPER, seed=2) for flag in (False, True)}  # fmt: skip
    assert uninterrupted[False].evaluations > uninterrupted[True].evaluations
    assert resumed["settings"]["failed_prefixes"] is failed_prefixes
    assert resumed["evaluations"] == uninterrupted[failed_prefixes].evaluations
    assert resumed["best"]["sequence"] == uninterrupted[failed_prefixes].sequence.tolist()
    assert main([*args, "--force"]) == 0  # afresh: the default
    assert read_result(out)["settings"]["failed_prefixes"] is True
    assert read_result(out)["evaluations"] == uninterrupted[True].evaluations


def test_fresh_run_ignores_an_old_checkpoint(tmp_path):
    """Without --resume an old checkpoint (even of another run) is discarded; --force lets a
    fresh run replace a finished one."""
    out = tmp_path / "run"
    assert main([*TINY, "--no-figures", "--checkpoint-every", "1", "--out", str(out)]) == 0
    first = read_result(out)
    again = ["--quiet", "--no-figures", "--force", "--out", str(out)]
    assert main(["--pop", "12", "--gens", "3", *again]) == 0
    assert read_result(out)["settings"]["population"] == 12
    assert main([*TINY, *again, "--checkpoint-every", "1"]) == 0
    assert read_result(out)["best"] == first["best"]


def test_bad_arguments_exit_2_from_a_real_process(tmp_path):
    done = run_train_ga("--pop", "1", "--out", str(tmp_path / "x"))
    assert done.returncode == 2
    assert "--pop must be at least 3" in done.stderr and "got 1" in done.stderr
    assert not (tmp_path / "x").exists()


# -- the entry points --------------------------------------------------------------------


def test_train_ga_py_help_from_the_repo_root():
    done = subprocess.run(
        [sys.executable, "train_ga.py", "--help"],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("usage: ua-train-ga")
    for option in ("--scenario", "--pop", "--gens", "--seed", "--no-virtual-force", "--out",
                   "--resume", "--checkpoint-every", "--no-figures", "--quiet"):  # fmt: skip
        assert option in done.stdout


def test_console_script_is_installed():
    script = Path(sys.executable).parent / "ua-train-ga"
    if not script.exists():
        pytest.skip(f"no console script at {script} (package not installed in this env)")
    done = subprocess.run([str(script), "--help"], capture_output=True, text=True, timeout=120,
                          check=False)  # fmt: skip
    assert done.returncode == 0 and done.stdout.startswith("usage: ua-train-ga")


@pytest.mark.parametrize("sequence", [[2] * 20, [0] * 20], ids=["completed", "failed"])
def test_trajectory_csv_has_a_row_per_state(tmp_path, sequence):
    from optimizers.cli.results import write_trajectory_csv

    rollout = simulate(PAPER, sequence)
    assert rollout.completed == (sequence[0] == 2)
    path = write_trajectory_csv(rollout, tmp_path / "trajectory.csv")
    with open(path, newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == rollout.steps + 1
    if rollout.completed:
        assert len(rows) == PAPER.n_steps + 1
    assert [float(v) for v in list(rows[-1].values())[1:7]] == rollout.final_state.tolist()
