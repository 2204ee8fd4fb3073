"""One wall-time limit for every solver on the leaderboard (``--time-limit``, the field's
convention): the same for all by default, in every row with what stopped the job, a job it
stops is a valid row that says so and that the tables count, the OMPL planners' own
``time_limit`` setting is the same deadline, and rows written before these fields still
load."""

from __future__ import annotations

import json

import pytest

pytest.importorskip(
    "ompl.control", reason="the OMPL planners need the `planning` extra (pip install ompl)"
)

from optimizers.benchmark.leaderboard import RESULTS_FILE  # noqa: E402
from optimizers.benchmark.leaderboard.report import write_outputs  # noqa: E402
from optimizers.benchmark.leaderboard.row_checks import forged_rows, row_problem  # noqa: E402
from optimizers.benchmark.leaderboard.store import ResultsLog  # noqa: E402
from optimizers.benchmark.suite import load_suite  # noqa: E402
from optimizers.cli.leaderboard import DEFAULT_TIME_LIMIT, main, parse_args  # noqa: E402
from ua_env import simulate  # noqa: E402

SUITE = "ua-bench-v2"
SCENARIO = "last-passage"


def _run(out, *extra):
    return main(["--suite", SUITE, "--scenarios", SCENARIO, "--seeds", "0,", "--workers", "1",
                 "--stats-reps", "100", "--out", str(out), "--quiet", *extra])  # fmt: skip


def test_one_time_limit_for_every_solver_by_default():
    args = parse_args(["--suite", SUITE])
    assert args.time_limit == DEFAULT_TIME_LIMIT
    assert {"ompl-rrt", "ompl-kpiece", "ompl-est", "ga", "receding"} <= set(args.solvers)
    for name in args.solvers:  # no solver-specific cap hidden in the settings any more
        assert args.settings[name] == {}, name
    assert parse_args(["--suite", SUITE, "--time-limit", "none"]).time_limit is None
    assert parse_args(["--suite", SUITE, "--time-limit", "2.5"]).time_limit == 2.5
    for bad in ("0", "-1", "inf", "nan", "soon"):
        with pytest.raises(SystemExit) as exc:
            parse_args(["--suite", SUITE, "--time-limit", bad])
        assert exc.value.code == 2
    with pytest.raises(SystemExit):
        parse_args(["--suite", SUITE, "--submission", "x.json", "--time-limit", "5"])


def test_a_tiny_limit_gives_valid_rows_that_say_so(tmp_path):
    """--time-limit 0.05 on three kinds of solver: the OMPL planner and random search are
    stopped by it (a valid best, replayed), constant's one batch is not; every row records
    the limit and what stopped it, and the board counts the stopped rows."""
    out = tmp_path / "lb"
    assert _run(out, "--solvers", "ompl-rrt,random,constant", "--time-limit", "0.05") == 0
    rows = {r["solver"]: r for r in map(json.loads, (out / RESULTS_FILE).read_text().splitlines())}
    scenario = load_suite(SUITE)[SCENARIO].scenario
    for name, row in rows.items():
        assert row["time_limit"] == 0.05 and row["budget"] == 5_000, name
        assert row["settings"] == {}
        replay = simulate(scenario, row["sequence"])
        assert replay.score == row["score"] and replay.outcome.label == row["outcome"]
    for name in ("ompl-rrt", "random"):
        assert rows[name]["stopped_by"] == "time" and rows[name]["capped"] is True
        assert 1 <= rows[name]["evaluations"] < 5_000
    assert rows["constant"]["stopped_by"] is None and rows["constant"]["capped"] is False
    board = (out / "leaderboard.md").read_text()
    assert "wall-time limit: 0.05 s per job; 2 of the 3 jobs with a limit stopped by it" in board
    assert "wall-time limit of random: 0.05 s per job; 1 of its 1 jobs stopped by it" in board
    for name in rows:
        assert f"| {name} |" in board  # ranked: every row was read back as a valid one
    summary = json.loads((out / "leaderboard.json").read_text())["wall_time_caps"]
    assert {s["solver"]: s["capped"] for s in summary} == {"constant": 0, "ompl-rrt": 1,
                                                          "random": 1}  # fmt: skip


def test_the_ompl_setting_is_the_same_deadline(tmp_path):
    out = tmp_path / "lb"
    settings = '{"ompl-rrt": {"time_limit": 0.05}}'
    assert _run(out, "--solvers", "ompl-rrt", "--solver-settings", settings) == 0
    (row,) = [json.loads(line) for line in (out / RESULTS_FILE).read_text().splitlines()]
    assert row["settings"] == {"time_limit": 0.05}
    assert row["time_limit"] == 0.05  # the smaller of the setting and the board's limit
    assert row["stopped_by"] == "time" and row["capped"] is True
    assert "wall-time limit of ompl-rrt: 0.05 s per job; 1 of its 1 jobs stopped" in (
        out / "leaderboard.md"
    ).read_text()


def test_rows_without_the_new_fields_still_load_and_count(tmp_path):
    """Rows of older versions: an OMPL row capped by its setting (``capped``, no
    ``time_limit`` / ``stopped_by``) and a row with none of the three."""
    out = tmp_path / "lb"
    assert _run(out, "--solvers", "ompl-rrt,constant", "--time-limit", "0.05") == 0
    rows = [json.loads(line) for line in (out / RESULTS_FILE).read_text().splitlines()]
    old = tmp_path / "old"
    old.mkdir()
    with (old / RESULTS_FILE).open("w") as handle:
        for row in rows:
            for field in ("time_limit", "stopped_by", "capped"):
                row.pop(field)
            if row["solver"] == "ompl-rrt":
                row["settings"] = {"time_limit": 0.05}
                row["capped"] = True
            handle.write(json.dumps(row) + "\n")
    log = ResultsLog(old / RESULTS_FILE)
    read = list(log.read().values())
    assert log.skipped == [] and len(read) == 2
    assert all(row_problem(r) is None for r in read)
    suite = load_suite(SUITE)
    scenarios = {e.id: (r["scenario_digest"], e.scenario) for e in suite.entries for r in read
                 if e.id == r["scenario"]}  # fmt: skip
    assert forged_rows(read, scenarios) == []
    data = write_outputs(read, suite, old, stats_reps=100)
    assert data["wall_time_caps"] == [
        {"solver": "ompl-rrt", "time_limits": [0.05], "jobs": 1, "capped": 1}
    ]
    board = (old / "leaderboard.md").read_text()
    assert "| ompl-rrt |" in board and "| constant |" in board
    # A row whose new fields are wrong is refused, not misread.
    bad = dict(read[0], stopped_by="tired")
    assert "stopped_by" in row_problem(bad)


def test_the_report_and_the_header_count_stopped_rows_by_one_rule():
    """Rows of every age (``stopped_by`` set, ``stopped_by`` null beside ``capped``, only
    ``capped``, neither): the report's per-solver caps and the board header count the same
    stopped rows, and a row a limit stopped counts once."""
    from optimizers.benchmark.leaderboard.provenance import board_header
    from optimizers.benchmark.leaderboard.report import _wall_time_caps

    forms = [{"stopped_by": "time"}, {"stopped_by": "budget"}, {"stopped_by": None, "capped": True},
             {"capped": True}, {"capped": False}, {}]  # fmt: skip
    rows = [{"kind": "run", "solver": "s", "settings": {}, "budget": 10, "time_limit": 5.0,
             **form} for form in forms]  # fmt: skip
    (caps,) = _wall_time_caps(rows)
    (header,) = board_header(rows, None)["solvers"]
    assert caps["capped"] == header["stopped_by_limit"] == 3
    assert caps["jobs"] == header["rows"] == len(forms)
