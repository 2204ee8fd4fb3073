"""``ua-leaderboard``'s pool workers never outlive it: SIGKILL or SIGTERM the command while
its workers run long jobs, and every worker (and the resource tracker) is gone within
seconds. Real processes throughout: the command, its spawned workers, /proc."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers_solvers import REPO_ROOT

pytestmark = pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")

# Two GA jobs far too long to finish during the test.
LONG_JOBS = ["--suite", "ua-bench-v1", "--scenarios", "paper", "--solvers", "ga", "--seeds", "0,1",
             "--budget", "1000000",
             "--workers", "2", "--quiet", "--solver-settings",
             json.dumps({"ga": {"population": 100, "generations": 10000}})]  # fmt: skip


def _children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie has ended; only its parent has not read its status


def _start_with_workers(out: Path) -> tuple[subprocess.Popen, list[int]]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "optimizers.cli.leaderboard", *LONG_JOBS, "--out", str(out)],
        cwd=REPO_ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 300
    while True:
        children = _children(proc.pid)
        workers = [c for c in children if b"spawn_main" in _cmdline(c)]
        if len(workers) >= 2:
            time.sleep(1.0)  # let them start their jobs
            return proc, _children(proc.pid)
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.monotonic() < deadline, "no workers within 300 s"
        time.sleep(0.1)


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def _all_gone(pids: list[int], within: float) -> list[int]:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        left = [p for p in pids if _alive(p)]
        if not left:
            return []
        time.sleep(0.2)
    return [p for p in pids if _alive(p)]


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_no_worker_outlives_the_leaderboard(tmp_path, sig):
    proc, children = _start_with_workers(tmp_path / "lb")
    try:
        os.kill(proc.pid, sig)
        proc.wait(timeout=60)
        left = _all_gone(children, within=30)
    finally:
        for pid in children:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert not left, f"processes left running after {sig.name}: {left}"
    if sig == signal.SIGTERM:
        assert proc.returncode == 130  # as an interrupt: rows kept, tables written
        assert "interrupted" in proc.stderr.read().decode()
