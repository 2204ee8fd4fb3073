"""``benchmarks/bench_ga_goal.py --solver``: the goal-reaching comparison of any registered
solver, its defaults with ``--settings`` against its baseline; a bad solver or setting is
argparse's error line (after its usage), exit 2, before any run."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "bench_ga_goal.py"


def bench(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, str(SCRIPT), *args], env=env, capture_output=True,
                          text=True, timeout=600)  # fmt: skip


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--solver", "nosuch"], "--solver: unknown solver 'nosuch'"),
        (["--solver", "annealing", "--settings", '{"nosuch": 1}'], "--settings: "),
    ],
)
def test_a_bad_solver_or_setting_is_one_error_line_and_exit_2(args, words):
    done = bench(*args)
    assert done.returncode == 2 and done.stdout == ""
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith(f"bench_ga_goal.py: error: {words}"), last


def test_another_solver_runs_both_variants_on_the_named_scenario():
    pytest.importorskip("nevergrad", reason="the nevergrad solver needs the `blackbox` extra")
    done = bench("--solver", "nevergrad", "--scenarios", "last-crossing", "--seeds", "1",
                 "--budget", "60", "--settings", '{"restart_after": 20}')  # fmt: skip
    assert done.returncode == 0, done.stderr
    out = done.stdout
    assert "nevergrad: new = defaults + {'restart_after': 20}, old = defaults + {}" in out
    rows = [line for line in out.splitlines() if line.startswith("| last-crossing |")]
    assert len(rows) == 2  # printed as it ran, then in the table
    cells = [c.strip() for c in rows[-1].strip("|").split("|")]
    assert cells[1] in ("0/1", "1/1") and cells[3] in ("0/1", "1/1")  # old, then new
    assert "| total |" in out and "wall time new / old:" in out
