"""``ua-leaderboard`` / ``leaderboard.py``: every solver on every scenario of the benchmark suite.

Run mode: each *job* is one solver on one scenario of the suite with one seed, and every job
gets the same budget of evaluations (distinct rollouts, :mod:`optimizers.base`), so the
solvers are compared at equal cost::

    ua-leaderboard                                   # all solvers but ppo, ua-bench-v1, seeds 0..4
    ua-leaderboard --solvers ga,random --seeds 10 --budget 20000 --out runs/lb
    ua-leaderboard --scenarios paper,random-00 --seeds 0,1 --budget 300 \\
        --solver-settings '{"ga": {"population": 20, "generations": 5}}'
    ua-leaderboard --backend ray                     # a local Ray cluster of --workers CPUs
    ua-leaderboard --backend ray --address auto      # an existing cluster (``ray start``)

Submission mode scores the sequences of a planner that ran elsewhere, without any search::

    ua-leaderboard --submission my-planner.json [--suite ...] [--out DIR]

where the file is ``{"name": "my-planner", "sequences": {"paper": [2, 2, ...], ...}}``: one
PSC sequence per scenario id of the suite (any subset of the suite). Each sequence is
played with :func:`ua_env.simulate`; its row shows seed and evaluations as ``-``. A bad
file (not JSON, an unknown scenario id, a sequence of the wrong length, a gene that is not
an integer PSC index) is refused with a one-line message naming the problem, exit code 2.

Options (run mode):

===================== ===========================================================
``--suite``           packaged suite name or suite TOML path (``ua-bench-v1``)
``--scenarios``       comma-separated scenario ids of the suite (default: all)
``--solvers``         comma-separated solver names (default: every registered
                      solver but ``ppo``, including third-party ones registered
                      through the ``ua_env.solvers`` entry-point group)
``--seeds``           ``0,1,2`` (a list; ``5,`` for the single seed 5) or ``N``
                      meaning 0 .. N-1 (default 5)
``--budget``          evaluations per job (default 5000)
``--solver-settings`` JSON object of constructor arguments per solver, e.g.
                      ``'{"ga": {"population": 50}}'``
``--backend``         ``local`` (a process pool) or ``ray``
``--address``         Ray cluster address (``auto``: ``RAY_ADDRESS`` or the cluster
                      of ``ray start``); without it a local cluster is started
``--workers``         parallel jobs (default: the CPU count); with ``--address``
                      the cluster's own CPUs decide
``--out``             output folder (default ``leaderboard/``)
``--export-ompl-db``  also write the suite's runs to this SQLite file in the schema of
                      OMPL's benchmark database (:mod:`optimizers.ompl_db`)
``--stats-reps``      bootstrap replications of the suite statistics (default 2000)
``--quiet``           no progress lines on stderr
===================== ===========================================================

Parallelism: jobs run in separate worker processes (``spawn`` processes for the local
backend, Ray workers for ``ray``), each with one numba thread; the workers are the
parallelism. A rollout does not depend on the thread count, so neither does any result:
both backends and any worker count give the same rows.

Files in ``--out``:

* ``results.jsonl``: one JSON object per finished job (or scored submission sequence),
  appended by the driver as each job finishes, flushed and fsync'ed. It is the record: the
  tables below are rebuilt from it after every run. A job already in it (same solver,
  scenario, seed, budget, suite name and version, scenario contents and solver settings)
  is not run again, so an interrupted run resumes where it stopped; a job key found twice
  in the file counts once (the first line wins); an unreadable line (a crash mid-write)
  is skipped with a warning.
* ``leaderboard.md``: the overall ranking, then one table per scenario, then the package
  versions. See :func:`aggregate` and :func:`rank` for what the columns mean.
* ``leaderboard.csv``: one row per solver x scenario aggregate.
* ``leaderboard.json``: the aggregates, the ranking and the run's metadata.
* ``leaderboard.png``: each solver's mean score on each scenario divided by the best mean
  score there (log scale; 1 is the best solver).
* the report (:mod:`optimizers.board_report`): the suite statistics of
  :mod:`optimizers.rliable_stats` (a section of ``leaderboard.md``, key ``rliable`` of
  ``leaderboard.json``, ``leaderboard-rliable.png``, ``leaderboard-profiles.png``,
  ``leaderboard-improvement.png``), the anytime curves of :mod:`optimizers.anytime` (key
  ``anytime``, ``anytime-evaluations.png``, ``anytime-time.png``) and ``leaderboard.html``,
  all of it on one self-contained page (:mod:`optimizers.web_report`).

The tables show every row of ``results.jsonl`` that belongs to the suite (name, version and
scenario contents), so runs of other solvers into the same folder add up. If one solver
appears with several budgets or settings, each configuration is its own entry, labelled
e.g. ``ga[budget=300]`` or ``ga[population=20,generations=5]``.

Exit codes: 0 success; 1 some jobs failed (the others are written, rerun to retry); 2 bad
arguments or a bad submission; 130 interrupted (finished jobs are kept).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import math
import multiprocessing
import os
import re
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from optimizers.anytime import improvements
from optimizers.board_report import write_board_report
from optimizers.cli_args import positive_int
from optimizers.ompl_db import export_ompl_db
from optimizers.registry import available_solvers, get_solver
from optimizers.results import package_versions, write_csv, write_json
from optimizers.rliable_stats import DEFAULT_REPS as DEFAULT_STATS_REPS
from optimizers.suite import DEFAULT_SUITE, Suite, load_suite
from ua_env.rollouts.simulate import SimulationResult, simulate, validate_sequence
from ua_env.scenarios.scenario import Scenario, ScenarioError

__all__ = [
    "Job",
    "ResultsLog",
    "aggregate",
    "build_parser",
    "load_submission",
    "main",
    "parse_args",
    "rank",
    "run_job",
    "score_submission",
    "t_quantile_975",
    "warm_up",
    "write_outputs",
]

RESULTS_FILE = "results.jsonl"
DEFAULT_BUDGET = 5_000
DEFAULT_SEEDS = 5
DEFAULT_OUT = Path("leaderboard")
#: Registered solvers left out unless named: ppo trains a network, far beyond a budget of
#: rollouts on a CPU, and has its own command.
EXCLUDED_BY_DEFAULT = ("ppo",)
RAY_MISSING = 'the Ray backend needs Ray: pip install "ua-env[distributed]"'
#: What a submission name may hold: it becomes a table cell and a plot label.
SUBMISSION_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,63}")

#: Two-sided 95 % quantiles of Student's t, t_{0.975, df}, for df = 1 .. 30.
_T_975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
          2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
          2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042)  # fmt: skip

#: (kind, solver, scenario id, scenario digest, seed, budget, suite, suite version,
#: settings as canonical JSON): what makes two rows the same job.
JobKey = tuple[str, str, str, str, Any, Any, str, int, str]
_KEY_FIELDS = (
    "kind",
    "solver",
    "scenario",
    "scenario_digest",
    "seed",
    "budget",
    "suite",
    "suite_version",
    "settings",
)


def t_quantile_975(df: int) -> float:
    """t_{0.975, df}: the half-width of a 95 % interval is this times the standard error.

    Taken from a table for df 1 .. 30 and 1.96 (the normal quantile) beyond, so that the
    tables do not depend on whether scipy is installed.
    """
    if df < 1:
        raise ValueError(f"degrees of freedom must be >= 1, got {df}")
    return _T_975[df - 1] if df <= len(_T_975) else 1.96


def canonical_json(value: Any) -> str:
    """One spelling per value (sorted keys, no spaces): settings compare as strings."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


def scenario_digest(scenario: Scenario) -> str:
    """A short hash of a scenario's contents.

    Part of the job key, so that rows of a suite file edited without a new version are
    never mistaken for rows of the current one.
    """
    text = json.dumps(scenario.to_dict(), sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


# -- jobs -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Job:
    """One solver on one scenario of the suite with one seed and budget.

    ``scenario`` travels with the job (it pickles), so a worker, possibly on another
    machine of a Ray cluster, needs no suite file.
    """

    solver: str
    scenario_id: str
    scenario: Scenario
    seed: int
    budget: int
    settings: Mapping[str, Any] = field(default_factory=dict)
    suite: str = DEFAULT_SUITE
    suite_version: int = 1

    @property
    def key(self) -> JobKey:
        return (
            "run",
            self.solver,
            self.scenario_id,
            scenario_digest(self.scenario),
            self.seed,
            self.budget,
            self.suite,
            self.suite_version,
            canonical_json(dict(self.settings)),
        )

    def label(self) -> str:
        return f"{self.solver} on {self.scenario_id}, seed {self.seed}"


def _rollout_fields(rollout: SimulationResult) -> dict[str, Any]:
    return {
        "score": float(rollout.score),
        "energy": float(rollout.energy),
        "outcome": rollout.outcome.label,
        "steps": int(rollout.steps),
        "max_angle_error": float(rollout.max_angle_error),
        "min_clearance": _finite_or_none(rollout.min_clearance),  # None: no obstacles
        "sequence": [int(c) for c in rollout.sequence],
    }


def run_job(job: Job) -> dict[str, Any]:
    """Run one job and return its row: a pure function of the job.

    Both backends call exactly this, in a worker process. The row holds the job key's
    fields, the rollout of the best sequence found (score, energy, outcome, steps,
    max_angle_error, min_clearance, sequence), the evaluations spent, the solve's wall
    time in seconds and its ``history``: ``[[evaluations, best score, seconds], ...]``,
    the entries where the best improved and the last one (the anytime curves of
    :mod:`optimizers.anytime` are drawn from it; rows written before it existed have none).
    """
    solver = get_solver(job.solver, **dict(job.settings))
    result = solver.solve(job.scenario, budget=job.budget, seed=job.seed)
    return {
        "kind": "run",
        "suite": job.suite,
        "suite_version": job.suite_version,
        "scenario": job.scenario_id,
        "scenario_digest": scenario_digest(job.scenario),
        "solver": job.solver,
        "settings": dict(job.settings),
        "seed": job.seed,
        "budget": job.budget,
        "virtual_force": True,
        **_rollout_fields(result.rollout),
        "evaluations": int(result.evaluations),
        "wall_time": float(result.wall_time),
        "history": improvements(result.timed_history()),
    }


_warmed_up = False


def warm_up(scenario: Scenario) -> None:
    """Load (or, after an edit to ``ua_env``, compile) the compiled rollout code now.

    The first rollout of a process pays for loading numba's cache (about 1 s) or for
    compiling (about a minute). Paid inside a job, it would land in that job's wall time.
    """
    from ua_env.rollouts.batch import simulate_batch

    zeros = np.zeros((1, scenario.n_intervals), dtype=np.int64)
    simulate_batch(scenario, zeros)
    simulate(scenario, zeros[0])


def _worker_run_job(job: Job) -> dict[str, Any]:
    """:func:`run_job` in a worker: one numba thread, as the workers are the parallelism,
    and the compiled code loaded before the job's clock starts."""
    global _warmed_up
    import numba

    numba.set_num_threads(1)
    if not _warmed_up:
        warm_up(job.scenario)
        _warmed_up = True
    return run_job(job)


# -- the results file -------------------------------------------------------------------


def row_key(row: Mapping[str, Any]) -> JobKey:
    """The job key of a row of ``results.jsonl`` (KeyError if a field is missing)."""
    values = [row[name] for name in _KEY_FIELDS]
    values[-1] = canonical_json(values[-1])
    return tuple(values)  # type: ignore[return-value]


class ResultsLog:
    """``results.jsonl``: rows appended one per line, each flushed and fsync'ed at once.

    A crash can cut the last line short; :meth:`read` skips such a line and :meth:`append`
    first ends it with a newline, so the fragment never swallows the next row.
    """

    def __init__(self, path: Path):
        self.path = Path(path)
        self.skipped: list[int] = []  # line numbers that were not a usable row

    def read(self) -> dict[JobKey, dict[str, Any]]:
        """The rows by job key, first occurrence first (later duplicates are dropped)."""
        rows: dict[JobKey, dict[str, Any]] = {}
        self.skipped = []
        if not self.path.exists():
            return rows
        with open(self.path, encoding="utf-8") as handle:
            for number, line in enumerate(handle, start=1):
                if not line.strip():
                    continue
                try:
                    row = json.loads(line)
                    key = row_key(row)
                except (json.JSONDecodeError, KeyError, TypeError):
                    self.skipped.append(number)
                    continue
                rows.setdefault(key, row)
        return rows

    def append(self, row: Mapping[str, Any]) -> None:
        text = json.dumps(dict(row), allow_nan=False, separators=(",", ":")) + "\n"
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a+b") as handle:
            size = handle.seek(0, os.SEEK_END)
            if size:
                handle.seek(size - 1)
                if handle.read(1) != b"\n":  # a line cut short by a crash
                    text = "\n" + text
            handle.write(text.encode("utf-8"))
            handle.flush()
            os.fsync(handle.fileno())


# -- backends -----------------------------------------------------------------------------

OnRow = Callable[[Job, dict[str, Any]], None]
OnError = Callable[[Job, BaseException], None]


def run_local(jobs: Sequence[Job], workers: int, on_row: OnRow, on_error: OnError) -> None:
    """Run ``jobs`` in a pool of ``workers`` spawned processes; report each as it finishes.

    ``spawn``, not ``fork``: a forked child inherits numba's thread pool in whatever state
    the parent's threads left it, which can deadlock.
    """
    if not jobs:
        return
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=context)
    try:
        futures = {pool.submit(_worker_run_job, job): job for job in jobs}
        for future in as_completed(futures):
            job = futures[future]
            try:
                row = future.result()
            except Exception as exc:  # the job's own error, or a dead worker
                on_error(job, exc)
            else:
                on_row(job, row)
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


class BackendError(RuntimeError):
    """The backend could not start: Ray missing, or no cluster at the address."""


def _import_ray():
    try:
        import ray
    except ImportError:
        raise BackendError(RAY_MISSING) from None
    return ray


def run_ray(
    jobs: Sequence[Job],
    workers: int,
    on_row: OnRow,
    on_error: OnError,
    *,
    address: str | None = None,
) -> None:
    """Run ``jobs`` as Ray tasks; report each as it finishes.

    Without ``address`` a local cluster of ``workers`` CPUs is started (and stopped at the
    end). Its workers get the driver's ``PYTHONPATH``, so solvers that a package on that
    path registers through the ``ua_env.solvers`` entry points load in them too. A task
    whose worker dies (killed, out of memory) is retried up to 3 times by Ray; an exception
    raised by the job itself is not retried: it would only fail again.
    """
    if not jobs:
        return
    ray = _import_ray()
    try:
        if address:
            ray.init(address=address, logging_level=logging.WARNING)
        else:
            # address="local": a fresh cluster even if another one runs on this machine.
            ray.init(
                address="local",
                num_cpus=workers,
                include_dashboard=False,
                logging_level=logging.WARNING,
                runtime_env={"env_vars": {"PYTHONPATH": os.environ.get("PYTHONPATH", "")}},
            )
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise BackendError(f"could not start Ray ({address or 'local cluster'}): {exc}") from exc
    try:
        task = ray.remote(max_retries=3, retry_exceptions=False)(_worker_run_job)
        pending = {task.remote(job): job for job in jobs}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                job = pending.pop(ref)
                try:
                    row = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    on_error(job, exc)
                else:
                    on_row(job, row)
    finally:
        ray.shutdown()


# -- submissions --------------------------------------------------------------------------


class SubmissionError(ValueError):
    """A submission file that cannot be scored; the message names the problem."""


def load_submission(path: str | Path, suite: Suite) -> tuple[str, dict[str, np.ndarray]]:
    """Read and check a submission file: its name and its sequences by scenario id.

    Raises :class:`SubmissionError` naming the problem: no such file, not JSON, not an
    object with exactly ``name`` and ``sequences``, a bad name, unknown scenario ids (all
    of them named), or a sequence that :func:`ua_env.rollouts.simulate.validate_sequence` refuses.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SubmissionError(f"{path}: no such file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SubmissionError(f"{path} is not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise SubmissionError(f"{path}: expected a JSON object with 'name' and 'sequences'")
    unknown = sorted(set(data) - {"name", "sequences"})
    missing = [k for k in ("name", "sequences") if k not in data]
    if unknown or missing:
        problems = [f"unknown key(s) {unknown}"] * bool(unknown) + [
            f"missing key(s) {missing}"
        ] * bool(missing)
        raise SubmissionError(f"{path}: {'; '.join(problems)}")
    name = data["name"]
    if not isinstance(name, str) or not SUBMISSION_NAME.fullmatch(name):
        raise SubmissionError(
            f"{path}: name must be 1-64 letters, digits or . _ + - (starting with a letter "
            f"or digit), got {name!r}"
        )
    if name in available_solvers():
        raise SubmissionError(f"{path}: name {name!r} is a registered solver; choose another")
    sequences = data["sequences"]
    if not isinstance(sequences, dict) or not sequences:
        raise SubmissionError(f"{path}: 'sequences' must be a non-empty object of scenario ids")
    unknown_ids = [i for i in sequences if i not in suite.ids()]
    if unknown_ids:
        raise SubmissionError(
            f"{path}: unknown scenario id(s) {unknown_ids} for suite {suite.name!r}; "
            f"it has {suite.ids()}"
        )
    checked: dict[str, np.ndarray] = {}
    for scenario_id in suite.ids():  # the suite's order
        if scenario_id not in sequences:
            continue
        genes = sequences[scenario_id]
        where = f"{path}: sequences[{scenario_id!r}]"
        if not isinstance(genes, list):
            raise SubmissionError(f"{where} must be a list of PSC indices")
        for i, gene in enumerate(genes):
            # JSON true/false would pass as 1/0 through numpy; they are not indices.
            if isinstance(gene, bool) or not isinstance(gene, int | float):
                raise SubmissionError(
                    f"{where}[{i}] = {json.dumps(gene)} is not an integer PSC index"
                )
        scenario = suite[scenario_id].scenario
        n_controllers = math.comb(scenario.n_joints, len(scenario.arm.active))
        try:
            checked[scenario_id] = validate_sequence(genes, scenario.n_intervals, n_controllers)
        except (TypeError, ValueError) as exc:
            raise SubmissionError(f"{where}: {exc}") from None
    return name, checked


def score_submission(
    name: str, sequences: Mapping[str, np.ndarray], suite: Suite
) -> list[dict[str, Any]]:
    """Rows for a checked submission: each sequence played with :func:`ua_env.simulate`."""
    rows = []
    for scenario_id, sequence in sequences.items():
        scenario = suite[scenario_id].scenario
        rollout = simulate(scenario, sequence)
        rows.append(
            {
                "kind": "submission",
                "suite": suite.name,
                "suite_version": suite.version,
                "scenario": scenario_id,
                "scenario_digest": scenario_digest(scenario),
                "solver": name,
                "settings": {},
                "seed": None,
                "budget": None,
                "virtual_force": True,
                **_rollout_fields(rollout),
                "evaluations": None,
                "wall_time": None,
            }
        )
    return rows


# -- tables -------------------------------------------------------------------------------


def _suite_rows(rows: Iterable[Mapping[str, Any]], suite: Suite) -> list[dict[str, Any]]:
    """The rows that belong to ``suite``: its name, version and current scenario contents."""
    digests = {e.id: scenario_digest(e.scenario) for e in suite.entries}
    return [
        dict(row)
        for row in rows
        if row["suite"] == suite.name
        and row["suite_version"] == suite.version
        and digests.get(row["scenario"]) == row["scenario_digest"]
    ]


def _entry_labels(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Each row's leaderboard entry: the solver name, plus the budget and/or settings when
    the same solver appears in several configurations (they must not be averaged)."""
    configs: dict[str, set[tuple[Any, str]]] = {}
    for row in rows:
        configs.setdefault(row["solver"], set()).add(
            (row["budget"], canonical_json(row["settings"]))
        )
    labels = []
    for row in rows:
        variants = configs[row["solver"]]
        parts = []
        if len({b for b, _ in variants}) > 1:
            parts.append(f"budget={row['budget']}")
        if len({s for _, s in variants}) > 1:
            settings = row["settings"]
            parts.append(
                ",".join(f"{k}={canonical_json(v)}" for k, v in settings.items()) or "defaults"
            )
        labels.append(f"{row['solver']}[{';'.join(parts)}]" if parts else row["solver"])
    return labels


def _mean(values: Sequence[float]) -> float | None:
    return float(np.mean(values)) if len(values) else None


def aggregate(rows: Iterable[Mapping[str, Any]], suite: Suite) -> list[dict[str, Any]]:
    """One aggregate per leaderboard entry x scenario, over the seeds, with its rank.

    Fields: ``solver`` (the entry label), ``kind`` (``run`` or ``submission``),
    ``scenario``, ``runs``, ``seeds`` (list, or ``"-"`` for a submission), ``budget``,
    ``settings``, ``score_mean`` and ``score_ci95`` (half-width of the 95 % t interval over
    the runs; None for a single run), ``energy_mean`` (E over the *completed* runs),
    ``success_rate`` (completed / runs), ``final_error_mean`` (max_i |q_i - q_d,i| at the
    end [rad], completed runs), ``min_clearance`` (smallest link-obstacle distance of any
    completed run [m]), ``evaluations_mean``, ``wall_time_mean`` [s] (``"-"`` / None for a
    submission), ``wall_time_total`` [s], and ``rank`` (by mean score on the scenario,
    lower is better, tied means share the mean of their places).

    Energy, final error and clearance count completed runs only: a failed rollout stopped
    early, so its energy and final state say nothing about a finished motion. Its score
    carries the failure (:mod:`ua_env.physics.outcome`).
    """
    rows = _suite_rows(rows, suite)
    labels = _entry_labels(rows)
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for label, row in zip(labels, rows, strict=True):
        groups.setdefault((label, row["scenario"]), []).append(row)
    order = {scenario_id: i for i, scenario_id in enumerate(suite.ids())}
    aggregates = []
    for (label, scenario_id), group in groups.items():
        group.sort(key=lambda r: (r["seed"] is None, r["seed"] or 0))
        scores = [r["score"] for r in group]
        done = [r for r in group if r["outcome"] == "completed"]
        clearances = [r["min_clearance"] for r in done if r["min_clearance"] is not None]
        ci = None
        if len(scores) > 1:
            sem = float(np.std(scores, ddof=1)) / math.sqrt(len(scores))
            ci = t_quantile_975(len(scores) - 1) * sem
        submission = group[0]["kind"] == "submission"
        walls = [r["wall_time"] for r in group if r["wall_time"] is not None]
        aggregates.append(
            {
                "solver": label,
                "kind": group[0]["kind"],
                "scenario": scenario_id,
                "runs": len(group),
                "seeds": "-" if submission else [r["seed"] for r in group],
                "budget": group[0]["budget"],
                "settings": group[0]["settings"],
                "score_mean": float(np.mean(scores)),
                "score_ci95": ci,
                "energy_mean": _mean([r["energy"] for r in done]),
                "success_rate": len(done) / len(group),
                "final_error_mean": _mean([r["max_angle_error"] for r in done]),
                "min_clearance": min(clearances) if clearances else None,
                "evaluations_mean": "-" if submission else _mean([r["evaluations"] for r in group]),
                "wall_time_mean": _mean(walls),
                "wall_time_total": float(sum(walls)),
            }
        )
    for scenario_id in suite.ids():
        here = [a for a in aggregates if a["scenario"] == scenario_id]
        for a, r in zip(here, _average_ranks([a["score_mean"] for a in here]), strict=True):
            a["rank"] = r
    aggregates.sort(key=lambda a: (order[a["scenario"]], a["rank"], a["solver"]))
    return aggregates


def _average_ranks(values: Sequence[float]) -> list[float]:
    """Ranks 1 .. n of ``values`` (smallest first); equal values share their mean place."""
    order = sorted(range(len(values)), key=lambda i: values[i])
    ranks = [0.0] * len(values)
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and values[order[j + 1]] == values[order[i]]:
            j += 1
        for k in range(i, j + 1):
            ranks[order[k]] = (i + j) / 2 + 1
        i = j + 1
    return ranks


def rank(aggregates: Sequence[Mapping[str, Any]], suite: Suite) -> list[dict[str, Any]]:
    """The overall ranking: each entry's mean rank over the scenarios that have results.

    On each scenario the entries are ranked by mean score (ties share the mean of their
    places); an entry with no result on a scenario takes, with any others missing there,
    the last places, so leaving a hard scenario out never helps. Fields: ``solver``,
    ``kind``, ``mean_rank``, ``scenarios`` (with results of this entry), ``solved``
    (scenarios with a success rate > 0) and ``wall_time_total`` [s] (sum over its jobs;
    None for a submission). Sorted by mean rank, then most solved.
    """
    entries = sorted({a["solver"] for a in aggregates})
    kinds = {a["solver"]: a["kind"] for a in aggregates}
    scenarios = [s for s in suite.ids() if any(a["scenario"] == s for a in aggregates)]
    ranks: dict[str, list[float]] = {e: [] for e in entries}
    for scenario_id in scenarios:
        here = {a["solver"]: a for a in aggregates if a["scenario"] == scenario_id}
        missing = [e for e in entries if e not in here]
        for e, a in here.items():
            ranks[e].append(a["rank"])
        last = len(here) + (len(missing) + 1) / 2  # the mean of the places left
        for e in missing:
            ranks[e].append(last)
    table = []
    for e in entries:
        mine = [a for a in aggregates if a["solver"] == e]
        table.append(
            {
                "solver": e,
                "kind": kinds[e],
                "mean_rank": float(np.mean(ranks[e])),
                "scenarios": len(mine),
                "solved": sum(a["success_rate"] > 0 for a in mine),
                "wall_time_total": (
                    None if kinds[e] == "submission" else sum(a["wall_time_total"] for a in mine)
                ),
            }
        )
    table.sort(key=lambda r: (r["mean_rank"], -r["solved"], r["solver"]))
    for place, row in enumerate(table, start=1):
        row["place"] = place
    return table


# -- writing ------------------------------------------------------------------------------


def _seed_text(seeds: Iterable[int]) -> str:
    """``0-4`` for a run of consecutive seeds, else a comma list."""
    seeds = sorted(set(seeds))
    if not seeds:
        return "-"
    if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}-{seeds[-1]}"
    return ",".join(str(s) for s in seeds)


def _num(value: Any, spec: str = ".6g") -> str:
    if value is None:
        return "—"
    if isinstance(value, str):
        return value
    return format(value, spec)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _metadata(rows: Sequence[Mapping[str, Any]], suite: Suite) -> dict[str, Any]:
    runs = [r for r in rows if r["kind"] == "run"]
    return {
        "suite": {"name": suite.name, "version": suite.version, "scenarios": suite.ids()},
        "budgets": sorted({r["budget"] for r in runs}),
        "seeds": sorted({r["seed"] for r in runs}),
        "backends": sorted({r.get("backend") or "?" for r in runs}),
        "submissions": sorted({r["solver"] for r in rows if r["kind"] == "submission"}),
        "virtual_force": True,
        "versions": package_versions(),
    }


def render_markdown(
    aggregates: Sequence[Mapping[str, Any]],
    ranking: Sequence[Mapping[str, Any]],
    meta: Mapping[str, Any],
) -> str:
    """``leaderboard.md``. Wall-time columns come last in every table: they are the only
    cells that differ between two runs of the same jobs."""
    suite = meta["suite"]
    ranked = [s for s in suite["scenarios"] if any(a["scenario"] == s for a in aggregates)]
    lines = [
        f"# Leaderboard: {suite['name']} (version {suite['version']})",
        "",
        f"- budget: {', '.join(str(b) for b in meta['budgets']) or '-'} evaluations "
        "(distinct rollouts) per job",
        f"- seeds: {_seed_text(meta['seeds'])}",
        f"- backend: {', '.join(meta['backends']) or '-'}",
        f"- scenarios with results: {len(ranked)} of {len(suite['scenarios'])}",
    ]
    if meta["submissions"]:
        lines.append(f"- submissions: {', '.join(meta['submissions'])}")
    lines += [
        "- score: the penalised score of `ua_env.physics.outcome` (lower is better): the energy E "
        "of a completed rollout; any failure scores above every completed rollout, an "
        "earlier failure above a later one",
        "",
        "## Overall ranking",
        "",
        "| # | solver | mean rank | scenarios | solved | total wall time [s] |",
        "|---:|---|---:|---:|---:|---:|",
    ]
    for row in ranking:
        lines.append(
            f"| {row['place']} | {_cell(row['solver'])} | {row['mean_rank']:.2f} | "
            f"{row['scenarios']} | {row['solved']} | {_num(row['wall_time_total'], '.1f')} |"
        )
    lines += [
        "",
        f"Mean rank over the {len(ranked)} scenarios with results: on each, entries are "
        "ranked by mean score over the seeds (ties share the mean of their places); an "
        "entry without a result on a scenario takes the last places there. Solved: "
        "scenarios with a success rate above 0. Total wall time: the sum over the entry's "
        "jobs (solver time; the run itself took less, the jobs ran in parallel).",
        "",
        "## Scenarios",
        "",
        "Score: mean ± half-width of the 95 % t interval over the seeds. E, final error "
        "(max_i abs(q_i − q_d,i) at the end) and min clearance (smallest link–obstacle "
        "distance) count completed runs only (— if none completed). Success: completed "
        "runs / runs.",
    ]
    header = (
        "| # | solver | seeds | score (mean ± 95% CI) | E | success | final error [rad] "
        "| min clearance [m] | evaluations | wall time [s] |"
    )
    for scenario_id in ranked:
        lines += [
            "",
            f"### {scenario_id}",
            "",
            header,
            "|---:|---|---|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for a in (a for a in aggregates if a["scenario"] == scenario_id):
            seeds = a["seeds"] if isinstance(a["seeds"], str) else _seed_text(a["seeds"])
            score = _num(a["score_mean"])
            if a["score_ci95"] is not None:
                score += f" ± {_num(a['score_ci95'], '.3g')}"
            evaluations = _num(a["evaluations_mean"], ".0f")
            lines.append(
                f"| {_num(a['rank'], 'g')} | {_cell(a['solver'])} | {seeds} | {score} | "
                f"{_num(a['energy_mean'])} | {a['success_rate']:.0%} | "
                f"{_num(a['final_error_mean'], '.4f')} | {_num(a['min_clearance'], '.4f')} | "
                f"{evaluations} | {_num(a['wall_time_mean'], '.2f')} |"
            )
    versions = meta["versions"]
    lines += ["", "## Versions", "", ", ".join(f"{k} {v}" for k, v in versions.items()), ""]
    return "\n".join(lines)


def _csv_rows(aggregates: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    rows = []
    for a in aggregates:
        rows.append(
            {
                "scenario": a["scenario"],
                "rank": a["rank"],
                "solver": a["solver"],
                "kind": a["kind"],
                "runs": a["runs"],
                "seeds": a["seeds"]
                if isinstance(a["seeds"], str)
                else " ".join(str(s) for s in a["seeds"]),
                "budget": "-" if a["budget"] is None else a["budget"],
                "settings": canonical_json(a["settings"]),
                **{
                    k: "" if a[k] is None else a[k]
                    for k in (
                        "score_mean",
                        "score_ci95",
                        "energy_mean",
                        "success_rate",
                        "final_error_mean",
                        "min_clearance",
                        "evaluations_mean",
                        "wall_time_mean",
                    )
                },
            }
        )
    return rows


def write_plot(
    aggregates: Sequence[Mapping[str, Any]], scenario_ids: Sequence[str], path: Path
) -> Path | None:
    """``leaderboard.png``: mean score / best mean score per scenario, a dot per entry.

    Returns None (and writes nothing) without matplotlib, which is an optional dependency.
    """
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        return None
    scenarios = [s for s in scenario_ids if any(a["scenario"] == s for a in aggregates)]
    entries = sorted({a["solver"] for a in aggregates})
    best = {s: min(a["score_mean"] for a in aggregates if a["scenario"] == s) for s in scenarios}
    fig = Figure(figsize=(max(6.0, 0.55 * len(scenarios) + 3.0), 4.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    width = 0.7 / max(len(entries), 1)
    markers = "osD^v<>pPX*h"
    for i, entry in enumerate(entries):
        xs, ys = [], []
        for j, s in enumerate(scenarios):
            a = next((a for a in aggregates if a["scenario"] == s and a["solver"] == entry), None)
            if a is None or best[s] <= 0:
                continue
            xs.append(j + (i - (len(entries) - 1) / 2) * width)
            ys.append(a["score_mean"] / best[s])
        ax.plot(xs, ys, linestyle="none", marker=markers[i % len(markers)], label=entry)
    ax.axhline(1.0, color="0.6", linewidth=0.8, zorder=0)
    ax.set_yscale("log")
    ax.set_xticks(range(len(scenarios)), scenarios, rotation=45, ha="right")
    ax.set_ylabel("mean score / best mean score")
    ax.set_title("Leaderboard: score relative to the best solver per scenario (lower is better)")
    ax.grid(True, axis="y", which="major", alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize="small")
    fig.savefig(path, dpi=120)
    return path


def write_outputs(
    rows: Iterable[Mapping[str, Any]],
    suite: Suite,
    out: Path,
    *,
    stats_reps: int = DEFAULT_STATS_REPS,
    ompl_db: Path | None = None,
) -> dict[str, Any]:
    """Rewrite leaderboard.md/.csv/.json/.png/.html and the report's figures in ``out``
    from ``rows`` (and the OMPL database at ``ompl_db``, if given); return the JSON."""
    mine = _suite_rows(rows, suite)
    aggregates = aggregate(mine, suite)
    ranking = rank(aggregates, suite)
    meta = _metadata(mine, suite)
    out.mkdir(parents=True, exist_ok=True)
    text = render_markdown(aggregates, ranking, meta)
    # -- report: suite statistics, anytime curves, leaderboard.html, OMPL database --------
    labels = _entry_labels(mine)
    report, section = write_board_report(mine, labels, suite, out, aggregates=aggregates,
                                         ranking=ranking, meta=meta, reps=stats_reps)  # fmt: skip
    text = text.replace("\n## Versions\n", f"\n{section}\n## Versions\n" if section else
                        "\n## Versions\n")  # fmt: skip
    if ompl_db is not None:
        export_ompl_db(ompl_db, mine, labels, suite)
    # -- end of report ----------------------------------------------------------------------
    tmp = out / "leaderboard.md.tmp"
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, out / "leaderboard.md")
    write_csv(out / "leaderboard.csv", _csv_rows(aggregates))
    data = {**meta, "ranking": ranking, "aggregates": aggregates, **report}
    write_json(out / "leaderboard.json", data)
    write_plot(aggregates, suite.ids(), out / "leaderboard.png")
    return data


def format_ranking(ranking: Sequence[Mapping[str, Any]], n_scenarios: int) -> str:
    """The short ranking printed at the end."""
    width = max([len(r["solver"]) for r in ranking] + [6])
    lines = [f"{'#':>3}  {'solver':<{width}}  mean rank  solved  wall time [s]"]
    for r in ranking:
        wall = "-" if r["wall_time_total"] is None else f"{r['wall_time_total']:.1f}"
        lines.append(
            f"{r['place']:>3}  {r['solver']:<{width}}  {r['mean_rank']:>9.2f}  "
            f"{r['solved']:>3}/{n_scenarios:<2}  {wall:>13}"
        )
    return "\n".join(lines)


# -- command line -------------------------------------------------------------------------


def _names(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",")]
    if not all(names):
        raise argparse.ArgumentTypeError(f"expected comma-separated names, got {text!r}")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"a name is repeated in {text!r}")
    return names


def parse_seeds(text: str) -> list[int]:
    """``"0,1,2"`` (or ``"5,"``, one seed) -> those seeds; ``"N"`` -> 0 .. N-1."""
    text = text.strip()
    try:
        if "," in text:
            seeds = [int(s) for s in text.split(",") if s.strip()]
        else:
            count = int(text)
            if count < 1:
                raise argparse.ArgumentTypeError(f"a seed count must be >= 1, got {count}")
            seeds = list(range(count))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected seeds like 0,1,2 or a count N, got {text!r}"
        ) from None
    if not seeds or any(s < 0 for s in seeds):
        raise argparse.ArgumentTypeError(f"seeds must be non-negative integers, got {text!r}")
    if len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"a seed is repeated in {text!r}")
    return seeds


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ua-leaderboard",
        description="Run every solver on the benchmark suite at an equal evaluation budget "
        "(or score a submission) and write the leaderboard.",
        epilog="See the module docstring of optimizers.leaderboard for the output files.",
    )
    parser.add_argument("--suite", default=DEFAULT_SUITE, help="suite name or TOML path")
    parser.add_argument(
        "--scenarios",
        type=_names,
        default=None,
        metavar="ID,ID,...",
        help="scenario ids of the suite (default: all)",
    )
    parser.add_argument(
        "--solvers",
        type=_names,
        default=None,
        metavar="NAME,NAME,...",
        help="solvers to run (default: all registered but ppo)",
    )
    parser.add_argument(
        "--seeds",
        type=parse_seeds,
        default=None,
        metavar="0,1,2|N",
        help=f"seed list or count N meaning 0..N-1 (default {DEFAULT_SEEDS})",
    )
    parser.add_argument(
        "--budget",
        type=positive_int,
        default=None,
        metavar="EVALS",
        help=f"evaluations per job (default {DEFAULT_BUDGET})",
    )
    parser.add_argument(
        "--solver-settings",
        default=None,
        metavar="JSON",
        help='constructor arguments per solver, e.g. \'{"ga": {"population": 50}}\'',
    )
    parser.add_argument("--backend", choices=("local", "ray"), default=None)
    parser.add_argument("--address", default=None, help="Ray cluster address (ray backend)")
    parser.add_argument(
        "--workers", type=positive_int, default=None, help="parallel jobs (default: the CPU count)"
    )
    parser.add_argument(
        "--submission",
        type=Path,
        default=None,
        metavar="FILE.json",
        help="score this submission instead of running solvers",
    )
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder")
    parser.add_argument(
        "--export-ompl-db",
        type=Path,
        default=None,
        metavar="FILE.db",
        help="also write the runs as an OMPL benchmark database (SQLite)",
    )
    parser.add_argument(
        "--stats-reps",
        type=positive_int,
        default=DEFAULT_STATS_REPS,
        metavar="N",
        help=f"bootstrap replications of the suite statistics (default {DEFAULT_STATS_REPS})",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    return parser


_RUN_OPTIONS = (
    "scenarios",
    "solvers",
    "seeds",
    "budget",
    "solver_settings",
    "backend",
    "address",
    "workers",
)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Parse and check the arguments; any problem exits with code 2 and a message.

    Adds ``suite_obj`` (the selected :class:`~optimizers.suite.Suite`) and, in run mode,
    ``settings`` (solver name -> constructor arguments) to the namespace.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        suite = load_suite(args.suite)
    except (ScenarioError, FileNotFoundError, KeyError) as exc:
        parser.error(f"--suite: {exc}")
    if args.out.exists() and not args.out.is_dir():
        parser.error(f"--out {str(args.out)!r} exists and is not a directory")
    db = args.export_ompl_db
    if db is not None and (db.is_dir() or not db.parent.is_dir()):
        parser.error(f"--export-ompl-db {str(db)!r}: not a file path in an existing folder")
    if args.submission is not None:
        given = [f"--{o.replace('_', '-')}" for o in _RUN_OPTIONS if getattr(args, o) is not None]
        if given:
            parser.error(f"--submission takes only --suite and --out, not {', '.join(given)}")
        args.suite_obj = suite
        return args

    if args.scenarios is not None:
        unknown = [s for s in args.scenarios if s not in suite.ids()]
        if unknown:
            parser.error(
                f"--scenarios: unknown scenario id(s) {unknown} in suite {suite.name!r}; "
                f"it has {', '.join(suite.ids())}"
            )
        suite = suite.select(args.scenarios)
    args.suite_obj = suite
    registered = available_solvers()
    if args.solvers is None:
        args.solvers = [s for s in registered if s not in EXCLUDED_BY_DEFAULT]
    unknown = [s for s in args.solvers if s not in registered]
    if unknown:
        parser.error(f"--solvers: unknown solver(s) {unknown}; available: {', '.join(registered)}")
    args.seeds = args.seeds if args.seeds is not None else list(range(DEFAULT_SEEDS))
    args.budget = args.budget if args.budget is not None else DEFAULT_BUDGET
    args.backend = args.backend or "local"
    args.workers = args.workers or os.cpu_count() or 1
    if args.address is not None and args.backend != "ray":
        parser.error("--address needs --backend ray")
    if args.backend == "ray":
        import importlib.util

        if importlib.util.find_spec("ray") is None:
            parser.error(f"--backend ray: {RAY_MISSING}")

    settings: dict[str, Any] = {}
    if args.solver_settings is not None:
        try:
            settings = json.loads(args.solver_settings)
        except json.JSONDecodeError as exc:
            parser.error(f"--solver-settings is not valid JSON: {exc}")
        if not isinstance(settings, dict) or not all(
            isinstance(v, dict) for v in settings.values()
        ):
            parser.error(
                "--solver-settings must be a JSON object of objects, e.g. "
                '\'{"ga": {"population": 50}}\''
            )
        unknown = [s for s in settings if s not in registered]
        if unknown:
            parser.error(f"--solver-settings: unknown solver(s) {unknown}")
    args.settings = {name: settings.get(name, {}) for name in args.solvers}
    for name in args.solvers:
        try:  # build each solver once here: bad settings fail now, not in every job
            get_solver(name, **args.settings[name])
        except (TypeError, ValueError) as exc:
            parser.error(f"--solver-settings: {name}: {exc}")
    return args


def _progress(quiet: bool) -> Callable[[str], None]:
    def say(message: str) -> None:
        if not quiet:
            print(message, file=sys.stderr, flush=True)

    return say


def _read_log(log: ResultsLog) -> dict[JobKey, dict[str, Any]]:
    rows = log.read()
    if log.skipped:
        print(f"warning: {log.path}: skipped unreadable line(s) {log.skipped}", file=sys.stderr)
    return rows


def _finish(
    rows: Mapping[JobKey, Mapping[str, Any]], suite: Suite, args: argparse.Namespace
) -> None:
    """Rewrite the tables from every row and print the ranking."""
    out, quiet = args.out, args.quiet
    data = write_outputs(
        rows.values(), suite, out, stats_reps=args.stats_reps, ompl_db=args.export_ompl_db
    )
    ranked = len({a["scenario"] for a in data["aggregates"]})
    print(f"leaderboard of {suite.name} v{suite.version}: {ranked} scenario(s)")
    print(format_ranking(data["ranking"], ranked))
    if not quiet:
        print(
            f"wrote {out}/leaderboard.md, leaderboard.csv, leaderboard.json, "
            f"leaderboard.png, leaderboard.html, the report's figures, {RESULTS_FILE}"
        )
        if args.export_ompl_db is not None:
            print(f"wrote {args.export_ompl_db} (OMPL benchmark database)")


def _submit(args: argparse.Namespace) -> int:
    suite: Suite = args.suite_obj
    try:
        name, sequences = load_submission(args.submission, suite)
    except SubmissionError as exc:
        build_parser().error(f"--submission: {exc}")
    log = ResultsLog(args.out / RESULTS_FILE)
    say = _progress(args.quiet)
    rows = _read_log(log)
    if any(r["kind"] == "run" and r["solver"] == name for r in rows.values()):
        build_parser().error(f"--submission: {name!r} names solver rows in {log.path}")
    for row in score_submission(name, sequences, suite):
        key = row_key(row)
        old = rows.get(key)
        if old is not None:
            if old["sequence"] != row["sequence"]:
                build_parser().error(
                    f"--submission: {name!r} already has another sequence for "
                    f"{row['scenario']!r} in {log.path}; submit under another name"
                )
            continue  # the same sequence again: already on the board
        log.append(row)
        rows[key] = row
        say(f"{name} on {row['scenario']}: {row['outcome']}, score {row['score']:.6g}")
    _finish(rows, suite, args)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.submission is not None:
        return _submit(args)
    suite: Suite = args.suite_obj
    full_suite = load_suite(args.suite)  # the tables cover the whole suite's rows in --out
    say = _progress(args.quiet)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    log = ResultsLog(out / RESULTS_FILE)
    rows = _read_log(log)
    jobs = [
        Job(
            solver=name,
            scenario_id=entry.id,
            scenario=entry.scenario,
            seed=seed,
            budget=args.budget,
            settings=args.settings[name],
            suite=suite.name,
            suite_version=suite.version,
        )
        for name in args.solvers
        for entry in suite.entries
        for seed in args.seeds
    ]
    todo = [job for job in jobs if job.key not in rows]
    where = args.address or f"{args.workers} worker(s)"
    say(
        f"{len(jobs)} job(s), {len(jobs) - len(todo)} already in {log.path}, "
        f"{len(todo)} to run on {args.backend} ({where})"
    )
    failures: list[tuple[Job, BaseException]] = []
    finished = 0
    start = time.perf_counter()

    def on_row(job: Job, row: dict[str, Any]) -> None:
        nonlocal finished
        finished += 1
        row["backend"] = args.backend
        key = row_key(row)
        if key in rows:  # cannot happen for a pure run_job; never write a key twice
            return
        log.append(row)
        rows[key] = row
        say(
            f"[{finished}/{len(todo)}] {job.label()}: {row['outcome']}, score "
            f"{row['score']:.6g}, {row['evaluations']} evaluations, {row['wall_time']:.1f} s"
        )

    def on_error(job: Job, exc: BaseException) -> None:
        nonlocal finished
        finished += 1
        failures.append((job, exc))
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[-1]
        say(f"[{finished}/{len(todo)}] {job.label()}: FAILED: {first}")

    if todo and not args.address:
        # Compile here, once, if the cache is stale; otherwise every worker would compile
        # the same code at the same time. The workers then load it from the cache.
        warm_up(todo[0].scenario)
    try:
        if args.backend == "ray":
            run_ray(todo, args.workers, on_row, on_error, address=args.address)
        else:
            run_local(todo, args.workers, on_row, on_error)
    except KeyboardInterrupt:
        print(
            f"interrupted: {len(rows)} row(s) kept in {log.path}; rerun to resume", file=sys.stderr
        )
        _finish(rows, full_suite, args)
        return 130
    except BackendError as exc:
        print(f"ua-leaderboard: error: {exc}", file=sys.stderr)
        return 1
    if todo:
        say(f"ran {len(todo) - len(failures)} job(s) in {time.perf_counter() - start:.1f} s")
    _finish(rows, full_suite, args)
    if failures:
        print(
            f"ua-leaderboard: {len(failures)} job(s) failed (rerun to retry them):", file=sys.stderr
        )
        for job, exc in failures:
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[-1]
            print(f"  {job.label()}: {type(exc).__name__}: {first}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
