"""The OMPL solvers' wall-time cap on the leaderboard: on by default, in every row's
settings, and a job it stops is a valid row that says so and that the tables report."""

from __future__ import annotations

import json

import pytest

pytest.importorskip(
    "ompl.control", reason="the OMPL planners need the `planning` extra (pip install ompl)"
)

from optimizers.benchmark.leaderboard import RESULTS_FILE  # noqa: E402
from optimizers.benchmark.suite import load_suite  # noqa: E402
from optimizers.cli.leaderboard import OMPL_TIME_LIMIT, main, parse_args  # noqa: E402
from ua_env import simulate  # noqa: E402

SUITE = "ua-bench-v2"


OMPL_SOLVERS = ("ompl-rrt", "ompl-kpiece", "ompl-est")


def test_the_ompl_solvers_are_capped_by_default_and_the_others_not():
    args = parse_args(["--suite", SUITE])
    for name in args.solvers:
        expected = {"time_limit": OMPL_TIME_LIMIT} if name in OMPL_SOLVERS else {}
        assert args.settings[name] == expected, name
    assert set(OMPL_SOLVERS) <= set(args.solvers)
    given = parse_args(["--suite", SUITE, "--solvers", "ompl-est",
                        "--solver-settings", '{"ompl-est": {"time_limit": null}}'])  # fmt: skip
    assert given.settings == {"ompl-est": {"time_limit": None}}


def test_a_tiny_cap_gives_a_valid_reported_capped_row(tmp_path, capsys):
    out = tmp_path / "lb"
    settings = '{"ompl-rrt": {"time_limit": 0.05}}'
    code = main(["--suite", SUITE, "--scenarios", "last-passage", "--solvers", "ompl-rrt",
                 "--seeds", "0,", "--solver-settings", settings, "--workers", "1",
                 "--stats-reps", "100", "--out", str(out), "--quiet"])  # fmt: skip
    assert code == 0
    (row,) = [json.loads(line) for line in (out / RESULTS_FILE).read_text().splitlines()]
    assert row["settings"] == {"time_limit": 0.05} and row["capped"] is True
    assert 1 <= row["evaluations"] < row["budget"] == 5_000
    replay = simulate(load_suite(SUITE)["last-passage"].scenario, row["sequence"])
    assert replay.score == row["score"] and replay.outcome.label == row["outcome"]
    board = (out / "leaderboard.md").read_text()
    assert "wall-time cap of ompl-rrt: 0.05 s per job; 1 of its 1 jobs stopped by it" in board
    assert "| ompl-rrt |" in board  # ranked: the row was read back as a valid one
    summary = json.loads((out / "leaderboard.json").read_text())["wall_time_caps"]
    assert summary == [{"solver": "ompl-rrt", "time_limits": [0.05], "jobs": 1, "capped": 1}]
