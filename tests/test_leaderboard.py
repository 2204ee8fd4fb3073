"""``ua-leaderboard`` / ``leaderboard.py``: real runs on a small sub-suite, with both backends.

The runs are real processes (the command in a subprocess, its jobs in spawned workers or
in the workers of a real local Ray cluster) on two scenarios, two seeds and a budget of
200 evaluations, with small GA and receding-horizon settings.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from helpers_solvers import REPO_ROOT

from optimizers.benchmark.leaderboard import RESULTS_FILE, aggregate, rank, row_key, t_quantile_975
from optimizers.benchmark.suite import DEFAULT_SUITE, SUITE_V1, load_suite
from optimizers.cli.leaderboard import main, parse_args
from ua_env import simulate

SUITE = load_suite(SUITE_V1)
SCENARIOS = ("paper", "random-00")
SOLVERS = ("constant", "ga", "random", "receding")
SETTINGS = '{"ga": {"population": 20, "generations": 5}, "receding": {"horizon": 2}}'
TINY = ("--suite", SUITE_V1, "--scenarios", ",".join(SCENARIOS), "--solvers", ",".join(SOLVERS),
        "--seeds", "0,1",
        "--budget", "200", "--solver-settings", SETTINGS, "--workers", "2",
        "--stats-reps", "100")  # fmt: skip  (a small bootstrap: the report is tested elsewhere)
N_JOBS = len(SOLVERS) * len(SCENARIOS) * 2
OUTPUTS = ("results.jsonl", "leaderboard.md", "leaderboard.csv", "leaderboard.json",
           "leaderboard.png")  # fmt: skip
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: Row fields that measure time or say where a job ran: never compared between runs.
VOLATILE = ("wall_time", "backend")


def run_leaderboard(*args: str, env: dict | None = None, wrapper: bool = False,
                    timeout: float = 900) -> subprocess.CompletedProcess:  # fmt: skip
    """The command in a subprocess (``python leaderboard.py`` with ``wrapper``)."""
    entry = [str(REPO_ROOT / "leaderboard.py")] if wrapper else ["-m", "optimizers.cli.leaderboard"]
    return subprocess.run(
        [sys.executable, *entry, *args],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
        env=env,
    )


def read_lines(out: Path) -> list[dict]:
    text = (out / RESULTS_FILE).read_text(encoding="utf-8")
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def stable(rows: list[dict]) -> dict:
    """Rows by job key, without the volatile fields (and the history without its seconds)."""
    kept = {}
    for r in rows:
        row = {k: v for k, v in r.items() if k not in VOLATILE}
        if "history" in row:
            row["history"] = [entry[:2] for entry in row["history"]]
        kept[row_key(r)] = row
    return kept


def without_header(markdown: str) -> str:
    """leaderboard.md without its section on how the board was made (the date, command,
    load and wall time of the command: they differ from run to run by design)."""
    head, found, rest = markdown.partition("## How this board was made\n")
    return head + rest.partition("\n## The board\n")[2] if found else markdown


def without_timing(markdown: str) -> list[str]:
    """leaderboard.md with the last cell of every table row (always a wall time) blanked,
    and without its header of how the board was made."""
    lines = []
    for line in without_header(markdown).splitlines():
        if line.startswith("|"):
            line = line.rsplit("|", 2)[0]
        lines.append(line)
    return lines


def table_rows(markdown: str, scenario_id: str) -> list[list[str]]:
    """The cells of the rows of one scenario's table in leaderboard.md."""
    section = markdown.split(f"### {scenario_id}\n", 1)[1].lstrip("\n").split("\n\n", 1)[0]
    rows = [line.strip("|").split("|") for line in section.splitlines()[2:]]
    return [[cell.strip() for cell in row] for row in rows]


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    """One real local run through the top-level ``leaderboard.py``."""
    out = tmp_path_factory.mktemp("local") / "lb"
    done = run_leaderboard(*TINY, "--out", str(out), wrapper=True)
    assert done.returncode == 0, done.stderr
    return done, out


# -- local backend ------------------------------------------------------------------------


def test_local_run_writes_every_output(local_run):
    done, out = local_run
    assert {p.name for p in out.iterdir()} >= set(OUTPUTS)
    assert (out / "leaderboard.png").read_bytes()[:8] == PNG_MAGIC
    rows = read_lines(out)
    assert len(rows) == N_JOBS == len(stable(rows))
    assert {(r["solver"], r["scenario"], r["seed"]) for r in rows} == {
        (s, c, seed) for s in SOLVERS for c in SCENARIOS for seed in (0, 1)
    }
    for row in rows:
        assert row["budget"] == 200 and row["suite"] == "ua-bench-v1"
        assert 1 <= row["evaluations"] <= 200
        assert row["backend"] == "local" and row["wall_time"] > 0
        assert len(row["sequence"]) == SUITE[row["scenario"]].scenario.n_intervals
    ga = next(r for r in rows if r["solver"] == "ga")
    assert ga["settings"] == {"population": 20, "generations": 5}
    # stdout: the short ranking, one line per solver
    for solver in SOLVERS:
        assert re.search(rf"^\s+\d\s+{solver}\s", done.stdout, re.MULTILINE), done.stdout


def test_tables_have_a_row_per_solver_and_scenario(local_run):
    _, out = local_run
    markdown = (out / "leaderboard.md").read_text(encoding="utf-8")
    for scenario_id in SCENARIOS:
        assert sorted(r[1] for r in table_rows(markdown, scenario_id)) == sorted(SOLVERS)
    assert "ua-bench-v1 (version 1)" in markdown and "budget: 200" in markdown
    assert "seeds: 0,1" in markdown and "backend: local" in markdown
    assert "numba" in markdown and "## Overall ranking" in markdown
    with open(out / "leaderboard.csv", newline="", encoding="utf-8") as handle:
        table = list(csv.DictReader(handle))
    assert sorted((r["solver"], r["scenario"]) for r in table) == sorted(
        (s, c) for s in SOLVERS for c in SCENARIOS
    )
    data = json.loads((out / "leaderboard.json").read_text(encoding="utf-8"))
    assert sorted(r["solver"] for r in data["ranking"]) == sorted(SOLVERS)
    assert [r["place"] for r in data["ranking"]] == [1, 2, 3, 4]
    assert data["suite"]["name"] == "ua-bench-v1" and data["budgets"] == [200]


def test_aggregates_match_the_rows(local_run):
    _, out = local_run
    rows = read_lines(out)
    data = json.loads((out / "leaderboard.json").read_text(encoding="utf-8"))
    for a in data["aggregates"]:
        mine = [r for r in rows if r["solver"] == a["solver"] and r["scenario"] == a["scenario"]]
        scores = [r["score"] for r in mine]
        assert a["runs"] == 2 and a["seeds"] == [0, 1]
        assert a["score_mean"] == pytest.approx(np.mean(scores), rel=1e-12)
        half = t_quantile_975(1) * np.std(scores, ddof=1) / math.sqrt(2)
        assert a["score_ci95"] == pytest.approx(half, rel=1e-9, abs=1e-9)
        done = [r for r in mine if r["outcome"] == "completed"]
        scenario = SUITE[a["scenario"]].scenario
        reached = [r for r in done if simulate(scenario, r["sequence"]).reached_goal]
        assert a["success_rate"] == len(reached) / 2  # success: the goal reached
        assert a["completion_rate"] == len(done) / 2
        assert all(r["reached_goal"] == (r in reached) for r in mine)
        if done:
            assert a["energy_mean"] == pytest.approx(np.mean([r["energy"] for r in done]))
        if reached:  # the gaps to the references count goal-reaching runs only
            energies = [r["energy"] for r in reached]
            assert a["energy_reached_mean"] == pytest.approx(np.mean(energies))
        else:
            assert a["energy_reached_mean"] is None
        # the scores in the file are those of replaying the sequences
        replay = simulate(SUITE[a["scenario"]].scenario, mine[0]["sequence"])
        assert replay.score == mine[0]["score"]


def test_rerun_does_no_job_and_writes_the_same_tables(local_run, tmp_path):
    _, first = local_run
    out = tmp_path / "lb"
    shutil.copytree(first, out)
    before = (out / RESULTS_FILE).read_bytes()
    done = run_leaderboard(*TINY, "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert f"{N_JOBS} already in" in done.stderr and "0 to run" in done.stderr
    assert (out / RESULTS_FILE).read_bytes() == before
    # Nothing ran, so even the timing columns are the same.
    assert without_header((out / "leaderboard.md").read_text()) == without_header(
        (first / "leaderboard.md").read_text()
    )
    assert (out / "leaderboard.csv").read_text() == (first / "leaderboard.csv").read_text()


def test_interrupted_run_resumes_with_only_the_missing_jobs(local_run, tmp_path):
    _, first = local_run
    full = (first / RESULTS_FILE).read_text(encoding="utf-8").splitlines(keepends=True)
    keep = 5
    out = tmp_path / "lb"
    out.mkdir()
    (out / RESULTS_FILE).write_text("".join(full[:keep]), encoding="utf-8")
    done = run_leaderboard(*TINY, "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert f"{keep} already in" in done.stderr and f"{N_JOBS - keep} to run" in done.stderr
    rows = read_lines(out)
    assert len(rows) == N_JOBS
    old = [json.loads(line) for line in full]
    assert rows[:keep] == old[:keep]  # kept as they were
    assert set(stable(rows[keep:])) == set(stable(old[keep:]))  # only the missing ones ran
    assert stable(rows) == stable(old)  # and they equal the uninterrupted run's
    assert without_timing((out / "leaderboard.md").read_text()) == without_timing(
        (first / "leaderboard.md").read_text()
    )


def test_rows_made_under_other_defaults_are_refused_not_reused(local_run, tmp_path):
    """A row's key holds only the settings asked for (``{}``: the defaults), so rows written
    before a solver's defaults changed have the key of today's jobs. A board that would
    reuse them stops at once (exit 2, one line naming the solver and the setting), and the
    rows stay; rows from before ``resolved_settings`` existed cannot be told and resume."""
    _, first = local_run
    out = tmp_path / "lb"
    shutil.copytree(first, out)
    rows = read_lines(out)
    for row in rows:
        if row["solver"] == "random":  # as if its default batch size had been another
            row["resolved_settings"] = {**row["resolved_settings"], "batch_size": 7}
    changed = "".join(json.dumps(r) + "\n" for r in rows)
    (out / RESULTS_FILE).write_text(changed, encoding="utf-8")
    done = run_leaderboard(*TINY, "--out", str(out))
    assert done.returncode == 2
    error = done.stderr.strip().splitlines()[-1]
    assert "rows of random (batch_size)" in error and "new --out" in error, done.stderr
    assert (out / RESULTS_FILE).read_text(encoding="utf-8") == changed  # nothing lost
    for row in rows:
        row.pop("resolved_settings")
    (out / RESULTS_FILE).write_text("".join(json.dumps(r) + "\n" for r in rows))
    done = run_leaderboard(*TINY, "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert f"{N_JOBS} already in" in done.stderr and "0 to run" in done.stderr


def test_duplicate_keys_and_a_torn_line_never_duplicate_rows(local_run, tmp_path):
    _, first = local_run
    lines = (first / RESULTS_FILE).read_text(encoding="utf-8").splitlines(keepends=True)
    # a duplicate of row 0 with another score (as if written twice), then one row lost to
    # a crash half-way through writing it
    twin = json.loads(lines[0])
    twin["score"] = 1.0
    torn = lines[-1][: len(lines[-1]) // 2]
    out = tmp_path / "lb"
    out.mkdir()
    text = "".join(lines[:-1]) + json.dumps(twin) + "\n" + torn
    (out / RESULTS_FILE).write_text(text, encoding="utf-8")
    done = run_leaderboard(*TINY, "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "skipped 1 bad row(s): line" in done.stderr and "1 to run" in done.stderr
    # the rerun row starts on a line of its own, after the fragment
    file_lines = (out / RESULTS_FILE).read_text(encoding="utf-8").splitlines()
    assert file_lines[-2] == torn.rstrip("\n")
    assert stable([json.loads(file_lines[-1])]) == stable([json.loads(lines[-1])])
    with open(out / "leaderboard.csv", newline="", encoding="utf-8") as handle:
        table = list(csv.DictReader(handle))
    assert len(table) == len(SOLVERS) * len(SCENARIOS)  # no duplicated table rows
    first_row = json.loads(lines[0])
    cell = next(
        r for r in table if r["solver"] == first_row["solver"]
        and r["scenario"] == first_row["scenario"]
    )  # fmt: skip
    assert float(cell["score_mean"]) != pytest.approx(1.0)  # the first line won
    assert without_timing((out / "leaderboard.md").read_text()) == without_timing(
        (first / "leaderboard.md").read_text()
    )


# -- Ray backend --------------------------------------------------------------------------


def test_ray_backend_gives_the_rows_of_the_local_backend(local_run, tmp_path):
    _, first = local_run
    out = tmp_path / "lb"
    done = run_leaderboard(*TINY, "--backend", "ray", "--out", str(out))
    assert done.returncode == 0, done.stderr
    rows = read_lines(out)
    assert len(rows) == N_JOBS
    assert all(r["backend"] == "ray" for r in rows)
    assert stable(rows) == stable(read_lines(first))  # scores, sequences, evaluations...


CRASH_ONCE = '''
"""A test-only solver: its first job kills its own worker process, the retry searches."""

import os
import signal

from optimizers.solvers.base import Solver


class CrashOnce(Solver):
    name = "crash-once"

    def _search(self, problem):
        marker = os.environ["CRASH_ONCE_MARKER"]
        try:
            # O_EXCL: of two workers starting at once, exactly one creates it and dies
            os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            pass
        else:
            os.kill(os.getpid(), signal.SIGKILL)  # a real worker death, no exception
        size = min(10, problem.remaining)
        problem.evaluate(
            problem.rng.integers(0, problem.n_controllers, size=(size, problem.n_intervals))
        )
        return {}
'''


@pytest.fixture
def crash_once_package(tmp_path):
    """A folder holding the ``crash-once`` solver and its ``ua_env.solvers`` entry point."""
    folder = tmp_path / "site"
    info = folder / "crash_once_solver-0.0.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: crash-once-solver\nVersion: 0.0.0\n", encoding="utf-8"
    )
    (info / "entry_points.txt").write_text(
        "[ua_env.solvers]\ncrash-once = crash_once_solver:CrashOnce\n", encoding="utf-8"
    )
    (folder / "crash_once_solver.py").write_text(textwrap.dedent(CRASH_ONCE), encoding="utf-8")
    return folder


def test_killed_ray_worker_is_retried_without_losing_or_duplicating_rows(
    crash_once_package, tmp_path
):
    marker = tmp_path / "crashed"
    out = tmp_path / "lb"
    path = os.pathsep.join(p for p in (str(crash_once_package), os.environ.get("PYTHONPATH")) if p)
    env = {**os.environ, "PYTHONPATH": path, "CRASH_ONCE_MARKER": str(marker)}
    done = run_leaderboard("--backend", "ray", "--workers", "2", "--solvers", "crash-once,constant",
                           "--suite", SUITE_V1, "--scenarios", "paper", "--seeds", "0,1",
                           "--budget", "100",
                           "--out", str(out), env=env)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert marker.exists()  # a worker did die
    rows = read_lines(out)
    assert sorted((r["solver"], r["seed"]) for r in rows) == [
        ("constant", 0), ("constant", 1), ("crash-once", 0), ("crash-once", 1)
    ]  # fmt: skip
    assert all(r["outcome"] and len(r["sequence"]) == 20 for r in rows)
    # the third-party solver, found through the entry-point group, is on the leaderboard
    markdown = (out / "leaderboard.md").read_text(encoding="utf-8")
    assert sorted(r[1] for r in table_rows(markdown, "paper")) == ["constant", "crash-once"]
    assert "crash-once" in done.stdout


# -- submissions --------------------------------------------------------------------------


def write_submission(folder: Path, data, name: str = "submission.json") -> Path:
    path = folder / name
    path.write_text(data if isinstance(data, str) else json.dumps(data), encoding="utf-8")
    return path


def test_submission_is_scored_with_simulate(local_run, tmp_path):
    _, first = local_run
    out = tmp_path / "lb"
    shutil.copytree(first, out)
    rng = np.random.default_rng(7)
    sequences = {"paper": [2] * 20, "random-03": rng.integers(0, 3, 20).tolist()}
    path = write_submission(tmp_path, {"name": "my-planner", "sequences": sequences})
    done = run_leaderboard("--suite", SUITE_V1, "--submission", str(path), "--out", str(out))
    assert done.returncode == 0, done.stderr
    rows = [r for r in read_lines(out) if r["solver"] == "my-planner"]
    assert sorted(r["scenario"] for r in rows) == ["paper", "random-03"]
    for row in rows:
        replay = simulate(SUITE[row["scenario"]].scenario, sequences[row["scenario"]])
        assert row["score"] == replay.score and row["energy"] == replay.energy
        assert (
            row["outcome"] == replay.outcome.label and row["sequence"] == sequences[row["scenario"]]
        )
        assert row["seed"] is None and row["evaluations"] is None and row["kind"] == "submission"
    markdown = (out / "leaderboard.md").read_text(encoding="utf-8")
    paper = {r[1]: r for r in table_rows(markdown, "paper")}
    assert set(paper) == {*SOLVERS, "my-planner"}
    assert paper["my-planner"][2] == "-" and paper["my-planner"][10] == "-"  # seeds, evaluations
    assert [r[1] for r in table_rows(markdown, "random-03")] == ["my-planner"]
    with open(out / "leaderboard.csv", newline="", encoding="utf-8") as handle:
        mine = [r for r in csv.DictReader(handle) if r["solver"] == "my-planner"]
    assert {(r["seeds"], r["evaluations_mean"]) for r in mine} == {("-", "-")}
    assert "my-planner" in done.stdout

    # the same submission again adds nothing; another sequence under its name is refused
    count = len(read_lines(out))
    again = run_leaderboard("--suite", SUITE_V1, "--submission", str(path), "--out", str(out))
    assert again.returncode == 0
    assert len(read_lines(out)) == count
    sequences["paper"] = [1] * 20
    other = write_submission(tmp_path, {"name": "my-planner", "sequences": sequences}, "2.json")
    done = run_leaderboard("--suite", SUITE_V1, "--submission", str(other), "--out", str(out))
    assert done.returncode == 2 and "another sequence for 'paper'" in done.stderr


BAD_SUBMISSIONS = {
    "unknown scenario id": (
        {"name": "x", "sequences": {"paper": [2] * 20, "nowhere": [2] * 20, "moon": [0]}},
        r"unknown scenario id\(s\) \['nowhere', 'moon'\]",
    ),
    "wrong length": (
        {"name": "x", "sequences": {"paper": [2] * 19}},
        r"shape \(20,\), got \(19,\)",
    ),
    "gene out of range": (
        {"name": "x", "sequences": {"paper": [2] * 5 + [3] + [2] * 14}},
        r"sequence\[5\] = 3 is not a PSC index: valid are 0 \.\. 2",
    ),
    "non-integer gene": (
        {"name": "x", "sequences": {"paper": [2] * 19 + [1.5]}},
        r"integer controller indices",
    ),
    "string gene": (
        {"name": "x", "sequences": {"paper": [2] * 19 + ["2"]}},
        r"sequences\['paper'\]\[19\] = \"2\" is not an integer PSC index",
    ),
    "boolean gene": (
        {"name": "x", "sequences": {"paper": [True] + [2] * 19}},
        r"\[0\] = true is not an integer PSC index",
    ),
    "not JSON": ("{'name': 'x'", r"is not valid JSON"),
    "not an object": ("[1, 2]", r"expected a JSON object"),
    "missing sequences": ({"name": "x"}, r"missing key\(s\) \['sequences'\]"),
    "unknown key": ({"name": "x", "sequences": {"paper": [2] * 20}, "seed": 1}, r"\['seed'\]"),
    "a solver's name": ({"name": "ga", "sequences": {"paper": [2] * 20}}, r"registered solver"),
    "bad name": ({"name": "a|b", "sequences": {"paper": [2] * 20}}, r"name must be"),
}


@pytest.mark.parametrize("case", BAD_SUBMISSIONS)
def test_bad_submission_exits_2_naming_the_problem(case, tmp_path, capsys):
    data, message = BAD_SUBMISSIONS[case]
    path = write_submission(tmp_path, data)
    with pytest.raises(SystemExit) as exit_info:
        main(["--suite", SUITE_V1, "--submission", str(path), "--out", str(tmp_path / "lb")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err
    assert len(err.strip().splitlines()[-1]) > 0 and not (tmp_path / "lb" / RESULTS_FILE).exists()


def test_bad_submission_exits_2_in_a_real_process(tmp_path):
    path = write_submission(tmp_path, {"name": "x", "sequences": {"paper": [2] * 3}})
    done = run_leaderboard("--suite", SUITE_V1, "--submission", str(path),
                           "--out", str(tmp_path / "lb"))
    assert done.returncode == 2
    assert "shape (20,), got (3,)" in done.stderr.strip().splitlines()[-1]


# -- arguments ----------------------------------------------------------------------------

BAD_ARGUMENTS = {
    "unknown solver": (["--solvers", "ga,simplex"], r"unknown solver\(s\) \['simplex'\]"),
    "unknown scenario": (
        ["--scenarios", "middle-circle,mars"], r"unknown scenario id\(s\) \['mars'\]"
    ),
    "budget 0": (["--budget", "0"], r"--budget: .*positive integer"),
    "bad settings JSON": (["--solver-settings", "{ga: 1}"], r"not valid JSON"),
    "settings not objects": (["--solver-settings", '{"ga": 5}'], r"JSON object of objects"),
    "settings for no solver": (["--solver-settings", '{"gaa": {}}'], r"unknown solver\(s\)"),
    "unknown setting": (["--solver-settings", '{"ga": {"pop": 5}}'], r"ga: .*pop"),
    "bad setting value": (["--solver-settings", '{"ga": {"population": 1}}'], r"population"),
    "seed count 0": (["--seeds", "0"], r"--seeds"),
    "repeated seed": (["--seeds", "1,1"], r"repeated"),
    "negative seed": (["--seeds", "0,-1"], r"non-negative"),
    "address without ray": (["--address", "auto"], r"--address needs --backend ray"),
    "unknown backend": (["--backend", "dask"], r"invalid choice"),
    "unknown suite": (["--suite", "no-such-suite"], r"--suite"),
    "submission with run options": (["--submission", "x.json", "--seeds", "3"], r"only --suite"),
    "OMPL database in no folder": (["--export-ompl-db", "/no/such/dir/b.db"], r"--export-ompl-db"),
    "OMPL database is a folder": (["--export-ompl-db", "."], r"--export-ompl-db"),
    "no bootstrap": (["--stats-reps", "0"], r"--stats-reps: .*positive integer"),
}


@pytest.mark.parametrize("case", BAD_ARGUMENTS)
def test_bad_arguments_exit_2(case, capsys):
    argv, message = BAD_ARGUMENTS[case]
    with pytest.raises(SystemExit) as exit_info:
        parse_args(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err


def test_bad_arguments_exit_2_in_a_real_process(tmp_path):
    done = run_leaderboard("--solvers", "nope", "--out", str(tmp_path / "lb"))
    assert done.returncode == 2 and "unknown solver(s) ['nope']" in done.stderr


def test_ray_backend_without_ray_says_how_to_install_it(tmp_path):
    code = ("import sys; sys.modules['ray'] = None\n"
            "from optimizers.cli.leaderboard import main\n"
            "sys.exit(main(sys.argv[1:]))")  # fmt: skip
    done = subprocess.run(
        [sys.executable, "-c", code, "--backend", "ray", "--out", str(tmp_path / "lb")],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert done.returncode == 2
    assert 'pip install "ua-env[distributed]"' in done.stderr


def test_defaults():
    args = parse_args([])
    assert "ppo" not in args.solvers and {"ga", "random", "constant", "receding"} <= set(
        args.solvers
    )
    assert args.seeds == [0, 1, 2, 3, 4] and args.budget == 5000 and args.backend == "local"
    assert args.workers == os.cpu_count() and str(args.out) == "leaderboard"
    assert args.suite_obj.ids() == load_suite(DEFAULT_SUITE).ids() != SUITE.ids()
    assert args.suite_obj.name == "ua-bench-v3"
    assert parse_args(["--seeds", "3"]).seeds == [0, 1, 2]
    assert parse_args(["--seeds", "7,"]).seeds == [7]


# -- statistics ---------------------------------------------------------------------------


def test_t_table():
    scipy_stats = pytest.importorskip("scipy.stats")
    for df in range(1, 31):
        assert t_quantile_975(df) == pytest.approx(scipy_stats.t.ppf(0.975, df), abs=6e-4)
    assert t_quantile_975(31) == 1.96 and t_quantile_975(10**6) == 1.96


def _row(solver, scenario, seed, score, outcome="completed", kind="run"):
    entry = SUITE[scenario]
    from optimizers.benchmark.leaderboard import scenario_digest

    return {"kind": kind, "suite": SUITE.name, "suite_version": SUITE.version,
            "scenario": scenario, "scenario_digest": scenario_digest(entry.scenario),
            "solver": solver, "settings": {}, "seed": seed, "budget": 10, "score": score,
            "energy": score, "outcome": outcome, "max_angle_error": 0.1, "min_clearance": 0.2,
            "evaluations": 10, "wall_time": 1.0, "sequence": [0] * 20}  # fmt: skip


def test_ranks_average_ties_and_put_missing_entries_last():
    rows = [
        _row("a", "paper", 0, 1.0), _row("b", "paper", 0, 1.0), _row("c", "paper", 0, 3.0),
        _row("a", "random-00", 0, 5.0), _row("c", "random-00", 0, 4.0),
    ]  # fmt: skip
    aggregates = aggregate(rows, SUITE)
    ranks = {(a["solver"], a["scenario"]): a["rank"] for a in aggregates}
    assert ranks == {("a", "paper"): 1.5, ("b", "paper"): 1.5, ("c", "paper"): 3.0,
                     ("c", "random-00"): 1.0, ("a", "random-00"): 2.0}  # fmt: skip
    table = {r["solver"]: r for r in rank(aggregates, SUITE)}
    assert table["a"]["mean_rank"] == 1.75 and table["c"]["mean_rank"] == 2.0
    assert table["b"]["mean_rank"] == (1.5 + 3.0) / 2  # missing on random-00: last place
    assert table["a"]["place"] == 1 and table["b"]["scenarios"] == 1


def test_one_solver_in_two_configurations_is_two_entries():
    rows = [_row("ga", "paper", 0, 2.0), {**_row("ga", "paper", 0, 1.0), "budget": 20}]
    labels = sorted(a["solver"] for a in aggregate(rows, SUITE))
    assert labels == ["ga[budget=10]", "ga[budget=20]"]
