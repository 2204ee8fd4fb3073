"""The benchmark scripts' process and thread counts are capped by the commands' own checks
(``optimizers.cli.args``: 4 worker processes per CPU, threads up to the CPUs): a count
beyond ends the script with argparse's error line (after its usage) and exit code 2,
before any work."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    ("script", "option", "words"),
    [
        ("bench_suite_v2.py", "--workers", "workers (4 per CPU"),
        ("bench_mpc.py", "--threads", "threads (the CPUs of this machine)"),
        ("bench_ppo_throughput.py", "--numba-threads", "threads (the CPUs of this machine)"),
    ],
)
@pytest.mark.parametrize("value", ["100000", "0"])
def test_a_benchmark_refuses_a_count_out_of_range_with_exit_2(script, option, words, value):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), option, value],
                          env=env, capture_output=True, text=True, timeout=300)  # fmt: skip
    assert done.returncode == 2
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith(f"{script}: error: argument {option}:"), last
    if value != "0":
        assert words in last, last
    assert done.stdout == ""


@pytest.mark.parametrize(
    ("arguments", "words"),
    [
        (["--base", "HEAD", "--rounds", "100000"], "argument --rounds: expected 1 to 200 rounds"),
        (["--base", "HEAD", "--env-rounds", "0"], "argument --env-rounds: expected 1 to 200"),
        (["--base", "no-such-commit-anywhere"], "cannot check out --base 'no-such-commit"),
        (["--base-checkout", "EMPTY"], "holds no ua_env"),
    ],
)
def test_compare_warm_refuses_bad_arguments_before_any_benchmark(arguments, words, tmp_path):
    arguments = [str(tmp_path) if a == "EMPTY" else a for a in arguments]
    script = ROOT / "benchmarks" / "compare_warm.py"
    done = subprocess.run([sys.executable, str(script), *arguments],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 2
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("compare_warm"), last
    assert words in last, last
    assert "load average" not in done.stdout  # no round ran
