"""What one leaderboard job is (a solver on a scenario with a seed and a budget), how it
runs in a worker, and the key that names it in ``results.jsonl``."""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from optimizers.benchmark.anytime import improvements
from optimizers.benchmark.suite import DEFAULT_SUITE, RobustSpec, SweepSpec
from optimizers.benchmark.suite_robust import evaluate_plan, robust_objective_defaults
from optimizers.benchmark.suite_robust_v2 import closed_loop_policy, sweep_row
from optimizers.solvers.registry import get_solver
from ua_env.envs.safety import episode_cost
from ua_env.rollouts.simulate import SimulationResult, simulate
from ua_env.scenarios.scenario import Scenario

#: (kind, solver, scenario id, scenario digest, seed, budget, suite, suite version,
#: settings as canonical JSON, held-out plants of a robustness suite or None): what makes
#: two rows the same job.
JobKey = tuple[str, str, str, str, Any, Any, str, int, str, Any]
KEY_FIELDS = (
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
#: The key's last field, absent from the rows of suites without a robustness track.
HELDOUT_FIELD = "heldout_models"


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


def _plain(value: Any) -> Any:
    """A setting's value as JSON can hold it (``json.dumps``' ``default``)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    if isinstance(value, np.generic):
        return value.item()
    return str(value)  # a path, an enum, ...: its text


def resolved_settings(solver) -> dict[str, Any]:
    """Every constructor argument of ``solver`` as the instance holds it, defaults included,
    JSON-ready: what a row stores as ``resolved_settings`` beside the ``settings`` it was
    asked for (``{}`` for the defaults), so that rows from before and after a change of
    defaults can be told apart. A solver with a ``settings()`` method (``ga``, ``ppo``)
    gives its own; otherwise each constructor parameter that the instance keeps as an
    attribute of the same name is read back."""
    own = getattr(solver, "settings", None)
    if callable(own):
        values = own()
    else:
        parameters = inspect.signature(type(solver)).parameters.values()
        values = {
            p.name: getattr(solver, p.name)
            for p in parameters
            if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD) and hasattr(solver, p.name)
        }
    return json.loads(json.dumps(values, default=_plain))


def stale_settings(
    jobs: list[Job], rows: Mapping[JobKey, Mapping[str, Any]]
) -> dict[str, list[str]]:
    """The solvers whose rows in ``rows`` a board of ``jobs`` would reuse although they were
    made under other settings than the solver resolves to now, each with the names of the
    settings that differ: its defaults changed since those rows were written. The job key
    holds only the settings asked for (``{}`` for the defaults), so without this check a
    resumed board would rank old rows as the current solver's. Rows written before
    ``resolved_settings`` existed cannot be told apart and pass.

    A setting added to a solver after a row was written is missing from the row; the row
    ran with the value the solver's :attr:`~optimizers.solvers.base.Solver.ADDED_SETTINGS`
    gives it (what the solver did before the setting existed); a setting that is a record
    of fields (``mpc``'s ``settings``) takes the added fields the row's record lacks. So a
    new option whose default keeps the old behaviour does not refuse old rows, and one whose
    default changes it does."""
    now: dict[tuple[str, str], tuple[dict[str, Any], Mapping[str, Any]]] = {}
    changed: dict[str, set[str]] = {}
    for job in jobs:
        row = rows.get(job.key)
        if row is None or "resolved_settings" not in row:
            continue
        asked = job.solver_settings
        cache_key = (job.solver, canonical_json(asked))
        if cache_key not in now:
            solver = get_solver(job.solver, **asked)
            now[cache_key] = resolved_settings(solver), solver.ADDED_SETTINGS
        current, added = now[cache_key]
        then = {**{k: v for k, v in added.items() if k in current}, **row["resolved_settings"]}
        for name, fields in added.items():  # a record's added fields
            if isinstance(fields, Mapping) and isinstance(then.get(name), Mapping):
                then[name] = {**fields, **then[name]}
        differ = {n for n in then.keys() | current.keys() if then.get(n) != current.get(n)}
        if differ:
            changed.setdefault(job.solver, set()).update(differ)
    return {solver: sorted(names) for solver, names in sorted(changed.items())}


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


@dataclass(frozen=True)
class Job:
    """One solver on one scenario of the suite with one seed and budget.

    ``scenario`` travels with the job (it pickles), so a worker, possibly on another
    machine of a Ray cluster, needs no suite file. On a robustness suite ``robustness`` is
    the entry's record and ``heldout_models`` how many held-out plants the plan is judged
    on (:mod:`optimizers.benchmark.suite_robust`); ``settings`` may then hold, besides the solver's
    constructor arguments, ``robust``: the options of its robust objective
    (:mod:`optimizers.solvers.robust`; by default it trains on the entry's plant and uncertainty).
    ``time_limit``: the wall-time limit of the solve in seconds (None: none), the same for
    every solver of a board (``--time-limit``). It is a condition of the run, recorded in
    the row, not part of the key: a row whose limit did not stop it is the job's result at
    any larger limit too. On a sweep track (``ua-robust-v2``) ``sweep`` is the entry's grid
    (:mod:`optimizers.benchmark.suite_robust_v2`; the suite's version names it, so it is not
    in the key either: a row stores its grid and the row check refuses another).
    """

    solver: str
    scenario_id: str
    scenario: Scenario
    seed: int
    budget: int
    settings: Mapping[str, Any] = field(default_factory=dict)
    suite: str = DEFAULT_SUITE
    suite_version: int = 1
    robustness: RobustSpec | None = None
    heldout_models: int | None = None
    time_limit: float | None = None
    sweep: SweepSpec | None = None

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
            self.heldout_models,
        )

    def label(self) -> str:
        return f"{self.solver} on {self.scenario_id}, seed {self.seed}"

    @property
    def solver_settings(self) -> dict[str, Any]:
        """The solver's constructor arguments among ``settings`` (all but ``robust``, the
        options of the robust objective that the solve is handed), each string's
        :data:`ENTRY` and :data:`SEED` replaced by the job's entry id and seed
        (:func:`for_job`)."""
        return for_job({k: v for k, v in self.settings.items() if k != "robust"},
                       self.scenario_id, self.seed)  # fmt: skip


#: The placeholder a string setting may hold for the id of the entry a job runs on:
#: ``{"ppo": {"model_path": "runs/dr-ppo/{entry}/best_model.pt"}}`` plays each entry's own
#: policy, and the rows keep the setting as given, so they rank as one entrant.
ENTRY = "{entry}"
#: The placeholder for the job's seed: ``"runs/dr-ppo/{entry}/seed{seed}/best_model.pt"``
#: plays the policy trained with each seed, so that the seeds' rows (and the board's
#: intervals over seeds) are of independently trained policies.
SEED = "{seed}"


def for_job(
    settings: Mapping[str, Any], entry_id: str | None, seed: int | None
) -> dict[str, Any]:
    """``settings`` with :data:`ENTRY` and :data:`SEED` in every string value (top level)
    replaced by ``entry_id`` and ``seed`` (None leaves that placeholder); other values as
    they are."""

    def fill(text: str) -> str:
        text = text if entry_id is None else text.replace(ENTRY, entry_id)
        return text if seed is None else text.replace(SEED, str(seed))

    return {k: fill(v) if isinstance(v, str) else v for k, v in settings.items()}


def rollout_fields(rollout: SimulationResult) -> dict[str, Any]:
    return {
        "score": float(rollout.score),
        "energy": float(rollout.energy),
        "outcome": rollout.outcome.label,
        "steps": int(rollout.steps),
        "max_angle_error": float(rollout.max_angle_error),
        # a success: completed within the scenario's goal_tolerance (docs/outcomes.md)
        "reached_goal": bool(rollout.reached_goal),
        "min_clearance": _finite_or_none(rollout.min_clearance),  # None: no obstacles
        # the PSC env's episode cost: switching intervals inside the dangerous zone d_r
        "cost": episode_cost(rollout),
        "sequence": [int(c) for c in rollout.sequence],
    }


def run_job(job: Job) -> dict[str, Any]:
    """Run one job and return its row: a pure function of the job (but for a job that a
    wall-time cap stops: how far it gets depends on the machine).

    Both backends call exactly this, in a worker process. The row holds the job key's
    fields, ``resolved_settings`` (every setting the solver ran with, defaults included:
    :func:`resolved_settings`), the rollout of the best sequence found (score, energy,
    outcome, steps, max_angle_error, reached_goal, min_clearance, cost: the episode safety cost of
    :mod:`ua_env.envs.safety`, sequence), the evaluations spent, the solve's wall
    time in seconds, ``time_limit`` (the solve's wall-time limit in seconds, None for
    none), ``stopped_by`` (what ended it: ``"budget"``, ``"time"`` or None, the solver's
    own rule; :attr:`optimizers.solvers.base.SolveResult.stopped_by`), ``capped`` (whether
    the time limit stopped it, ``stopped_by == "time"``; rows before ``stopped_by`` have
    only this) and its ``history``:
    ``[[evaluations, best score, seconds], ...]``, the entries where the best improved and
    the last one (the anytime curves of :mod:`optimizers.benchmark.anytime` are drawn from it; rows
    written before it existed have none).
    On a robustness suite the row also holds ``heldout_models`` and ``robust``, the plan's
    figures on the held-out plants (:func:`optimizers.benchmark.suite_robust.evaluate_plan`);
    on a sweep track it holds ``sweep``, the robustness sweep of the plan or, for a
    closed-loop entrant, of its policy (:func:`optimizers.benchmark.suite_robust_v2.sweep_row`).
    """
    settings = job.solver_settings
    robust = job.settings.get("robust")
    if robust is not None and job.robustness is not None:
        robust = {**robust_objective_defaults(job.scenario, job.robustness), **robust}
    solver = get_solver(job.solver, **settings)
    extra = {} if robust is None else {"robust": robust}
    result = solver.solve(
        job.scenario, budget=job.budget, seed=job.seed, time_limit=job.time_limit, **extra
    )
    row = {
        "kind": "run",
        "suite": job.suite,
        "suite_version": job.suite_version,
        "scenario": job.scenario_id,
        "scenario_digest": scenario_digest(job.scenario),
        "solver": job.solver,
        "settings": dict(job.settings),
        "resolved_settings": resolved_settings(solver),
        "seed": job.seed,
        "budget": job.budget,
        "virtual_force": True,
        **rollout_fields(result.rollout),
        "evaluations": int(result.evaluations),
        "wall_time": float(result.wall_time),
        "time_limit": result.time_limit,
        "stopped_by": result.stopped_by,
        "capped": result.stopped_by == "time",
        "history": improvements(result.timed_history()),
    }
    if job.robustness is not None:
        row[HELDOUT_FIELD] = job.heldout_models
        row["robust"] = evaluate_plan(
            job.scenario, job.robustness, result.sequence, job.heldout_models
        )
    if job.sweep is not None:
        policy = closed_loop_policy(job.solver, job.scenario, settings, job.seed)
        row["sweep"] = sweep_row(job.scenario, job.sweep,
                                 result.sequence if policy is None else policy)  # fmt: skip
    return row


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


def worker_run_job(job: Job) -> dict[str, Any]:
    """:func:`run_job` in a worker: one numba thread, as the workers are the parallelism,
    and the compiled code loaded before the job's clock starts."""
    global _warmed_up
    import numba

    numba.set_num_threads(1)
    if not _warmed_up:
        warm_up(job.scenario)
        _warmed_up = True
    return run_job(job)
