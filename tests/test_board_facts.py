"""``benchmarks/board_facts.py``: the per-solver facts of a board, read back from real rows.

The rows are real leaderboard jobs (``run_job``: ``random`` and ``constant`` on one
ua-bench-v3 scenario, two seeds, a small budget); the script's counts must be the rows'
own, and a folder without rows is refused with exit 2 before anything is printed.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from optimizers.benchmark.leaderboard.jobs import Job, run_job
from optimizers.benchmark.suite import load_suite

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "board_facts.py"
SUITE = load_suite("ua-bench-v3")
ENTRY = SUITE.select(["last-polygon"]).entries[0]


def _facts(folder: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, str(SCRIPT), str(folder)], env=env,
                          capture_output=True, text=True, timeout=300)  # fmt: skip


def test_the_counts_and_misses_are_the_rows_own(tmp_path):
    rows = [
        run_job(Job(solver=solver, scenario_id=ENTRY.id, scenario=ENTRY.scenario, seed=seed,
                    budget=60, suite=SUITE.name, suite_version=SUITE.version))  # fmt: skip
        for solver in ("random", "constant")
        for seed in (0, 1)
    ]
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    done = _facts(tmp_path)
    assert done.returncode == 0, done.stderr
    table = {line.split("|")[1].strip(): line for line in done.stdout.splitlines()
             if line.startswith("| `")}  # fmt: skip
    for solver in ("random", "constant"):
        own = [r for r in rows if r["solver"] == solver]
        reached = sum(r["reached_goal"] for r in own)
        cells = [c.strip() for c in table[f"`{solver}`"].split("|")[2:-1]]
        assert cells[0] == f"{reached}/2"
        completed = sum(r["outcome"] == "completed" and not r["reached_goal"] for r in own)
        assert cells[1:3] == [str(completed), str(2 - reached - completed)]
    missed = [r for r in rows if not r["reached_goal"]]
    assert missed, "constant never reaches last-polygon's goal (it diverges)"
    for row in missed:
        assert f"{row['seed']} ({row['max_angle_error']:.3f}" in done.stdout
    assert f"| {ENTRY.id} |" in done.stdout  # the cost ratio against random's


def test_a_folder_without_rows_exits_2(tmp_path):
    done = _facts(tmp_path)
    assert done.returncode == 2
    assert "no results.jsonl" in done.stderr.strip().splitlines()[-1]
    assert done.stdout == ""
