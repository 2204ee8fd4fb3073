"""``ua-leaderboard --export-ompl-db FILE``: the runs as an OMPL benchmark database.

OMPL's ``ompl_benchmark_statistics.py`` turns the logs of ``ompl::tools::Benchmark`` into
an SQLite database, the format Planner Arena (plannerarena.org) and OMPL's own
``computeViews`` read. :func:`export_ompl_db` writes the leaderboard's rows in that
schema, so those tools read our results like any OMPL benchmark. The fixed tables are
created with exactly the statements of OMPL's ``readBenchmarkLog``
(``ompl/_benchmark_statistics.py`` in OMPL 2.0.1's wheel); the per-run and per-progress
properties are columns added to ``runs`` and ``progress``, as that function adds the
properties a log declares. The mapping:

=================== ==================================================================
``experiments``     one per scenario: name ``"<suite> v<version>: <scenario id>"``,
                    ``totaltime`` the sum of its runs' wall times [s], ``timelimit`` the
                    planners' wall-time limit [s] (a row's ``time_limit``, else its
                    settings'; the largest if they differ; 0 when no planner had one: our
                    limit is then only a budget of evaluations, stored in the added column
                    ``budget``), ``memorylimit`` 0, ``runcount`` the most runs of one
                    planner, ``version`` ``"ua-env <version>"``, ``hostname`` and
                    ``cpuinfo`` the machine's (name; CPU count and model), ``date`` the
                    export's time (UTC), ``seed`` the seeds, ``setup`` the scenario as JSON
``plannerConfigs``  one per leaderboard entry: ``name`` the entry label (``ga``,
                    ``ga[budget=300]``...), ``settings`` its budget and settings as JSON
``runs``            one per row: ``time`` (wall time [s]), ``solved`` (the best
                    rollout completed), ``approximate_solution`` (it did not), ``status``
                    (OMPL's status enum: 6 exact solution, 5 approximate solution),
                    ``best_cost`` (the penalised score: E when completed), ``energy`` (E
                    of a completed run, else NULL), ``outcome`` (our ``outcome`` enum),
                    ``solution_clearance`` [m], ``max_angle_error`` [rad],
                    ``evaluations``, ``seed``, ``time_limit`` [s] (NULL: none) and
                    ``stopped_by`` (``budget`` or ``time_limit``)
``progress``        one row per history entry: ``time`` [s], ``best_cost`` (best score
                    so far), ``iterations`` (evaluations so far)
``enums``           OMPL's ``status`` enum and ``outcome`` (completed, collision,
                    singular, diverged)
=================== ==================================================================

Submissions (rows without a seed or wall time) are runs with a NULL ``time``. The file is
written afresh (a temporary file renamed over the target), never appended to.
"""

from __future__ import annotations

import datetime
import json
import os
import sqlite3
import tempfile
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from optimizers.benchmark.leaderboard.provenance import limit_of, stopped_by
from optimizers.benchmark.leaderboard.provenance import machine as this_machine
from ua_env.physics.outcome import Outcome

__all__ = ["OMPL_SCHEMA", "STATUS", "export_ompl_db"]

#: The CREATE statements of OMPL's readBenchmarkLog (ompl/_benchmark_statistics.py).
OMPL_SCHEMA = """CREATE TABLE IF NOT EXISTS experiments
    (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512),
    totaltime REAL, timelimit REAL, memorylimit REAL, runcount INTEGER,
    version VARCHAR(128), hostname VARCHAR(1024), cpuinfo TEXT,
    date DATETIME, seed VARCHAR(24), setup TEXT);
    CREATE TABLE IF NOT EXISTS plannerConfigs
    (id INTEGER PRIMARY KEY AUTOINCREMENT,
    name VARCHAR(512) NOT NULL, settings TEXT);
    CREATE TABLE IF NOT EXISTS enums
    (name VARCHAR(512), value INTEGER, description TEXT,
    PRIMARY KEY (name, value));
    CREATE TABLE IF NOT EXISTS runs
    (id INTEGER PRIMARY KEY AUTOINCREMENT, experimentid INTEGER, plannerid INTEGER,
    FOREIGN KEY (experimentid) REFERENCES experiments(id) ON DELETE CASCADE,
    FOREIGN KEY (plannerid) REFERENCES plannerConfigs(id) ON DELETE CASCADE);
    CREATE TABLE IF NOT EXISTS progress
    (runid INTEGER, time REAL, PRIMARY KEY (runid, time),
    FOREIGN KEY (runid) REFERENCES runs(id) ON DELETE CASCADE)"""

#: OMPL's planner status enum (ompl::base::PlannerStatus), as its benchmark logs declare it.
STATUS = ("Unknown status", "Invalid start", "Invalid goal", "Unrecognized goal type",
          "Timeout", "Approximate solution", "Exact solution", "Crash", "Abort",
          "Infeasible")  # fmt: skip
EXACT, APPROXIMATE = STATUS.index("Exact solution"), STATUS.index("Approximate solution")

#: Columns added to ``runs`` and ``progress`` (name, SQL type as an OMPL log declares it).
RUN_COLUMNS = (("time", "REAL"), ("solved", "BOOLEAN"), ("approximate_solution", "BOOLEAN"),
               ("status", "ENUM"), ("best_cost", "REAL"), ("energy", "REAL"),
               ("outcome", "ENUM"), ("solution_clearance", "REAL"),
               ("max_angle_error", "REAL"), ("evaluations", "INTEGER"),
               ("seed", "INTEGER"), ("time_limit", "REAL"),
               ("stopped_by", "VARCHAR(32)"))  # fmt: skip
PROGRESS_COLUMNS = (("best_cost", "REAL"), ("iterations", "INTEGER"))
EXPERIMENT_COLUMNS = (("budget", "INTEGER"),)


def _version() -> str:
    try:
        return f"ua-env {metadata.version('ua-env')}"
    except metadata.PackageNotFoundError:
        return "ua-env 0.0.0"


def _fill(connection: sqlite3.Connection, rows: Sequence[Mapping[str, Any]],
          labels: Sequence[str], suite: Any, machine: Mapping[str, Any]) -> None:  # fmt: skip
    hostname = str(machine.get("hostname") or "")
    cpuinfo = f"{machine.get('cpu_count')} CPUs: {machine.get('cpu_model') or '?'}"
    c = connection.cursor()
    c.execute("PRAGMA FOREIGN_KEYS = ON")
    c.executescript(OMPL_SCHEMA)
    for table, columns in (("runs", RUN_COLUMNS), ("progress", PROGRESS_COLUMNS),
                           ("experiments", EXPERIMENT_COLUMNS)):  # fmt: skip
        for name, kind in columns:
            c.execute(f"ALTER TABLE {table} ADD {name} {kind}")
    c.executemany("INSERT INTO enums VALUES (?,?,?)",
                  [("status", i, d) for i, d in enumerate(STATUS)]
                  + [("outcome", int(o), o.label) for o in Outcome])  # fmt: skip

    planners: dict[str, int] = {}
    for label, row in zip(labels, rows, strict=True):
        if label not in planners:
            settings = json.dumps({"budget": row["budget"], **row["settings"]}, sort_keys=True)
            c.execute("INSERT INTO plannerConfigs (name, settings) VALUES (?,?)",
                      (label, settings))  # fmt: skip
            planners[label] = c.lastrowid

    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M:%S")
    for entry in suite.entries:
        mine = [(lab, r) for lab, r in zip(labels, rows, strict=True) if r["scenario"] == entry.id]
        if not mine:
            continue
        walls = [r["wall_time"] for _, r in mine if r["wall_time"] is not None]
        counts: dict[str, int] = {}
        for label, _ in mine:
            counts[label] = counts.get(label, 0) + 1
        budgets = sorted({r["budget"] for _, r in mine if r["budget"] is not None})
        seeds = sorted({r["seed"] for _, r in mine if r["seed"] is not None})
        limits = [limit_of(r) for _, r in mine if limit_of(r) is not None]
        c.execute(
            "INSERT INTO experiments (name, totaltime, timelimit, memorylimit, runcount, "
            "version, hostname, cpuinfo, date, seed, setup, budget) "
            "VALUES (?,?,?,?,?,?,?,?,?,?,?,?)",
            (f"{suite.name} v{suite.version}: {entry.id}", float(sum(walls)),
             max(limits) if limits else 0.0, 0.0, max(counts.values()), _version(), hostname,
             cpuinfo,
             date, ",".join(str(s) for s in seeds)[:24],
             json.dumps(entry.scenario.to_dict(), sort_keys=True, default=str),
             budgets[-1] if budgets else None),
        )  # fmt: skip
        experiment = c.lastrowid
        for label, row in mine:
            completed = row["outcome"] == "completed"
            names = ["experimentid", "plannerid", *(n for n, _ in RUN_COLUMNS)]
            values = (experiment, planners[label], row["wall_time"], int(completed),
                      int(not completed), EXACT if completed else APPROXIMATE, row["score"],
                      row["energy"] if completed else None, int(Outcome.parse(row["outcome"])),
                      row["min_clearance"], row["max_angle_error"], row["evaluations"],
                      row["seed"], limit_of(row),
                      None if row.get("kind") == "submission" else stopped_by(row))  # fmt: skip
            c.execute(f"INSERT INTO runs ({','.join(names)}) VALUES "
                      f"({','.join('?' * len(names))})", values)  # fmt: skip
            run = c.lastrowid
            for evaluations, best, seconds in row.get("history") or []:
                if seconds is None:
                    continue
                # OMPL's key is (runid, time): a repeated time keeps its first sample.
                c.execute("INSERT OR IGNORE INTO progress (runid, time, best_cost, iterations)"
                          " VALUES (?,?,?,?)", (run, seconds, best, evaluations))  # fmt: skip
    connection.commit()


def export_ompl_db(
    path: str | Path,
    rows: Sequence[Mapping[str, Any]],
    labels: Sequence[str],
    suite: Any,
    *,
    machine: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``rows`` (the suite's rows of ``results.jsonl``; ``labels[i]`` the leaderboard
    entry of ``rows[i]``) as an OMPL benchmark database at ``path``; see the module docstring.

    ``suite`` is the :class:`~optimizers.benchmark.suite.Suite` the rows belong to (its scenarios
    give the experiments); ``machine`` the ``hostname``, ``cpu_count`` and ``cpu_model`` of
    the experiments (:func:`~optimizers.benchmark.leaderboard.provenance.machine`, this one,
    by default). An existing file at ``path`` is replaced as a whole.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    os.close(fd)
    try:
        os.unlink(tmp)  # sqlite creates the file itself
        connection = sqlite3.connect(tmp)
        try:
            _fill(connection, rows, labels, suite, machine or this_machine())
        finally:
            connection.close()
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
