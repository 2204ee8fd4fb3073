"""How a board was made: the header of ``leaderboard.html``, ``leaderboard.md`` and
``leaderboard.json`` (key ``made``).

:func:`start_run` is called by ``ua-leaderboard`` before any work (the time, the command
line and the load average then); :func:`board_header` completes it when the tables are
written: the date (ISO 8601, UTC), the exact command, the project's version and git commit,
the machine (host name, CPU count and model), the load average at start and end, the
total wall time of the command, the version of every package that shaped the numbers
(:func:`optimizers.common.run_files.package_versions` plus OMPL, rliable, SciPy and
seaborn where installed), and per solver its budget(s), wall-time limit(s) and how many of
its rows a limit stopped.

Rows are read defensively: a row's ``time_limit`` / ``stopped_by`` when it has them, else
the ``time_limit`` of its settings and its ``capped`` flag (rows written before either
existed count as not stopped). Without :func:`start_run` (a board rewritten by a test or
from Python) the command, start load and wall time are None and the renderings say "not
recorded".
"""

from __future__ import annotations

import datetime
import os
import platform
import shlex
import subprocess
import time
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from optimizers.common.run_files import package_versions

__all__ = ["board_header", "cpu_model", "header_lines", "limit_of", "start_run", "stopped_by",
           "stopped_by_limit"]

#: Packages beyond run_files' list whose versions change a board's numbers or figures.
EXTRA_PACKAGES = ("ompl", "rliable", "scipy", "seaborn", "arch")
REPO_ROOT = Path(__file__).resolve().parents[3]


def _load() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):  # not on every platform
        return None


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def start_run(argv: Sequence[str], prog: str = "ua-leaderboard") -> dict[str, Any]:
    """What only the start of a run knows: its time, command line and load average."""
    return {"started": _now(), "command": shlex.join([prog, *argv]), "load_start": _load(),
            "clock": time.perf_counter()}  # fmt: skip


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else :func:`platform.processor`, else "?"."""
    try:
        for line in Path("/proc/cpuinfo").read_text(errors="replace").splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "?"


def _git_commit() -> str | None:
    """The commit of the checkout this code runs from (``+dirty`` with local changes);
    None outside a git checkout."""
    try:
        head = subprocess.run(["git", "-C", str(REPO_ROOT), "rev-parse", "HEAD"],
                              capture_output=True, text=True, timeout=10, check=True)  # fmt: skip
        status = subprocess.run(["git", "-C", str(REPO_ROOT), "status", "--porcelain",
                                 "--untracked-files=no"],
                                capture_output=True, text=True, timeout=10, check=True)  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    commit = head.stdout.strip()
    return f"{commit}+dirty" if status.stdout.strip() else commit


def _versions() -> dict[str, str]:
    versions = package_versions()
    for name in EXTRA_PACKAGES:
        try:
            versions.setdefault(name, metadata.version(name))
        except metadata.PackageNotFoundError:
            continue
    return versions


def limit_of(row: Mapping[str, Any]) -> float | None:
    """A row's wall-time limit [s]: its ``time_limit``, else its settings' (None: none)."""
    limit = row.get("time_limit")
    if limit is None:
        limit = (row.get("settings") or {}).get("time_limit")
    return None if limit is None or isinstance(limit, bool) else float(limit)


def stopped_by(row: Mapping[str, Any]) -> str:
    """What stopped a row's job: its ``stopped_by`` when it has one, else ``time_limit`` if
    it says ``capped``, else ``budget``."""
    value = row.get("stopped_by")
    if isinstance(value, str) and value:
        return value
    return "time_limit" if row.get("capped") else "budget"


def stopped_by_limit(row: Mapping[str, Any]) -> bool:
    """Whether a wall-time limit (not the budget) stopped the row's job."""
    reason = stopped_by(row)
    return "limit" in reason or "time" in reason


def machine() -> dict[str, Any]:
    """The host name, CPU count and CPU model of this machine."""
    return {"hostname": platform.node() or "?", "cpu_count": os.cpu_count(),
            "cpu_model": cpu_model(), "platform": platform.platform()}  # fmt: skip


def _solvers(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    by_solver: dict[str, dict[str, Any]] = {}
    for r in rows:
        if r.get("kind") != "run":
            continue
        s = by_solver.setdefault(r["solver"], {"solver": r["solver"], "budgets": set(),
                                               "time_limits": set(), "rows": 0,
                                               "stopped_by_limit": 0})  # fmt: skip
        if r.get("budget") is not None:
            s["budgets"].add(r["budget"])
        limit = limit_of(r)
        if limit is not None:
            s["time_limits"].add(limit)
        s["rows"] += 1
        s["stopped_by_limit"] += stopped_by_limit(r)
    return [{**s, "budgets": sorted(s["budgets"]), "time_limits": sorted(s["time_limits"])}
            for _, s in sorted(by_solver.items())]  # fmt: skip


def board_header(rows: Sequence[Mapping[str, Any]], run: Mapping[str, Any] | None) -> dict:
    """The header's facts (module docstring), JSON-ready; ``run`` from :func:`start_run`."""
    run = run or {}
    clock = run.get("clock")
    try:
        version = metadata.version("ua-env")
    except metadata.PackageNotFoundError:
        version = None
    return {
        "date": _now(),
        "started": run.get("started"),
        "command": run.get("command"),
        "ua_env_version": version,
        "git_commit": _git_commit(),
        "machine": machine(),
        "load_start": run.get("load_start"),
        "load_end": _load(),
        "wall_time": None if clock is None else round(time.perf_counter() - clock, 1),
        # the solver time of every row on the board, whichever command ran it
        "jobs_wall_time": round(sum(float(r.get("wall_time") or 0.0) for r in rows), 1),
        "versions": _versions(),
        "solvers": _solvers(rows),
    }


def _load_text(load: Sequence[float] | None) -> str:
    return "not recorded" if load is None else " / ".join(f"{x:.2f}" for x in load)


def _limits_text(s: Mapping[str, Any]) -> str:
    if not s["time_limits"]:
        return "no wall-time limit"
    limits = ", ".join(f"{t:g} s" for t in s["time_limits"])
    return f"wall-time limit {limits}; {s['stopped_by_limit']} of {s['rows']} rows stopped by it"


def header_lines(made: Mapping[str, Any]) -> list[tuple[str, str]]:
    """The header as (label, text) pairs, for both renderings."""
    m = made["machine"]
    wall = made["wall_time"]
    lines = [
        ("date", made["date"] + (f" (started {made['started']})" if made.get("started") else "")),
        ("command", made["command"] or "not recorded (tables rewritten from Python)"),
        ("project", f"ua-env {made['ua_env_version'] or '?'}, commit "
                    f"{made['git_commit'] or 'unknown (not a git checkout)'}"),
        ("machine", f"{m['hostname']}: {m['cpu_count']} CPUs, {m['cpu_model']}"),
        ("load average (1, 5, 15 min)",
         f"start {_load_text(made['load_start'])}; end {_load_text(made['load_end'])}"),
        ("total wall time", ("not recorded" if wall is None else f"{wall:.1f} s (this command)")
         + f"; the board's jobs: {made.get('jobs_wall_time') or 0:.1f} s of solver time "
           "summed (a rerun that runs no job reuses them)"),
        ("packages", ", ".join(f"{k} {v}" for k, v in made["versions"].items())),
    ]  # fmt: skip
    for s in made["solvers"]:
        budgets = ", ".join(str(b) for b in s["budgets"]) or "-"
        lines.append((f"solver {s['solver']}",
                      f"budget {budgets} evaluations; {_limits_text(s)}; {s['rows']} rows"))
    return lines
