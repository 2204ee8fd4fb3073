"""``ua-robust-v2``: the sweep track of the leaderboard (docs/robustness.md, "The robustness
track: ``ua-robust-v2``").

Three scenarios on the physical plant, each with the grid of the robustness sweep
(:func:`ua_env.robustness_sweep`, RealAIGym's six criteria) stored in the entry
(:class:`~optimizers.benchmark.suite.SweepSpec`):

* ``paper-physical``: the robustness benchmark's scenario
  (:func:`ua_env.scenarios.robust_benchmark.benchmark_scenario`: the paper arm, its
  ``[uncertainty]`` of +-5 % and sensor noise the prior of ``mpc``'s identification; a
  sweep's runs do not draw it, each varies one thing from nominal);
* ``first-circle-physical`` and ``middle-circle-physical`` of ``ua-bench-v3`` (copied
  inline with their best-known plans), the two physical scenarios already swept in the
  docs.

The grid (:data:`GRID`) is coarser than :func:`~ua_env.rollouts.robustness_sweep.default_levels`
so that the closed-loop entrants, which replan at every interval of every run, fit a
2-core machine: 57 runs per plan and entry (the ``model`` factors 0.9 and 1.1 on each of
the 12 parameters, three levels of every other criterion, three repeats of each noisy
level). Every entrant of an entry meets the same grid and the same noise streams (the
evaluation seed, never a solver's training seed), so their scores compare.

A job's row (:func:`sweep_row`) is the sweep of the plan its solver returns, or, for a
closed-loop entrant (:data:`CLOSED_LOOP`: ``mpc`` with its ``--solver-settings``, ``ppo``
with a saved ``model_path``), the sweep of the policy itself, told each run's plant by
the sweep.

    python -m optimizers.benchmark.suite_robust_v2 --write    # regenerate its TOML file
    python -m optimizers.benchmark.suite_robust_v2 --table    # the docs' table of the file
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Mapping
from typing import Any

from optimizers.benchmark.suite import Suite, SuiteEntry, SweepSpec, load_suite
from optimizers.benchmark.suite_robust import write_or_table
from optimizers.solvers.mpc.settings import ROBUST_SETTING
from ua_env.rollouts.robustness import EVALUATION_SEED
from ua_env.rollouts.robustness_sweep import (
    CRITERIA,
    SweepResult,
    criterion_groups,
    robustness_sweep,
)
from ua_env.scenarios.robust_benchmark import benchmark_scenario
from ua_env.scenarios.scenario import Scenario

__all__ = [
    "CLOSED_LOOP",
    "GRID",
    "SUITE_SWEEP",
    "build_sweep_suite",
    "closed_loop_policy",
    "entrant_settings",
    "expected_mode",
    "is_sweep",
    "markdown_table",
    "sweep_row",
    "sweep_spec",
]

SUITE_SWEEP = "ua-robust-v2"
SUITE_SWEEP_VERSION = 1
#: The ua-bench-v3 entries of the track.
V3_ENTRIES = ("first-circle-physical", "middle-circle-physical")
#: The track's grid: criterion -> (levels, repeats). The levels bracket where the plans
#: swept in docs/robustness.md start to fail (the paper's goal-rule plan keeps single
#: parameters from -10 % to +5 %, rate noise to 0.4 rad/s, torque noise to 0.015 N m,
#: pulses to 0.005 N m, delays to 20 ms); the delays are whole time steps at h = 10 ms.
GRID: dict[str, tuple[tuple[float, ...], int]] = {
    "model": ((0.9, 1.1), 1),
    "velocity_noise": ((0.1, 0.2, 0.4), 3),
    "torque_noise": ((0.005, 0.015, 0.03), 3),
    "torque_response": ((0.5, 1.0, 1.5), 1),
    "delay": ((0.0, 0.02, 0.04), 1),
    "perturbation": ((0.005, 0.015, 0.03), 3),
}


def sweep_spec() -> SweepSpec:
    """The grid of :data:`GRID` with the evaluation seed, as an entry stores it."""
    return SweepSpec(
        criteria=CRITERIA,
        levels={c: list(GRID[c][0]) for c in CRITERIA},
        repeats={c: GRID[c][1] for c in CRITERIA},
        seed=EVALUATION_SEED,
    )


def build_sweep_suite() -> Suite:
    """The suite (what ``--write`` stores): the benchmark's scenario and two of ua-bench-v3."""
    spec = sweep_spec()
    entries = [SuiteEntry("paper-physical", benchmark_scenario(), sweep=spec,
                          purpose="the paper arm on the physical plant (the robustness "
                          "benchmark's scenario; its [uncertainty] is mpc's prior)")]  # fmt: skip
    v3 = load_suite("ua-bench-v3")
    for entry_id in V3_ENTRIES:
        entry = v3[entry_id]
        entries.append(SuiteEntry(entry_id, entry.scenario, purpose=f"{entry.purpose} "
                                  "(ua-bench-v3)", best_known=entry.best_known,
                                  sweep=spec))  # fmt: skip
    return Suite(SUITE_SWEEP, SUITE_SWEEP_VERSION, tuple(entries))


def is_sweep(suite: Suite) -> bool:
    """Whether ``suite`` is a sweep track: every entry has a ``sweep`` record."""
    return bool(suite.entries) and all(getattr(e, "sweep", None) is not None
                                       for e in suite.entries)  # fmt: skip


def _mpc_policy(scenario: Scenario, settings: Mapping[str, Any], seed: int):
    from optimizers.solvers.mpc.batch import MPCBatchPolicy
    from optimizers.solvers.mpc.solver import MPCPolicy

    return MPCBatchPolicy(scenario, MPCPolicy(seed=seed, **dict(settings)))


def _ppo_policy(scenario: Scenario, settings: Mapping[str, Any], seed: int):
    from optimizers.solvers.ppo.policy import load_policy

    if settings.get("model_path") is None:
        raise ValueError("ppo on a sweep track plays a saved policy: give its model_path")
    policy = load_policy(settings["model_path"],
                         trust_pickle=bool(settings.get("trust_pickle", False)))  # fmt: skip
    return policy.closed_loop(scenario)


#: The closed-loop entrants: solver name -> (scenario, its settings, seed) -> the policy the
#: sweep plays (:func:`ua_env.robustness_sweep`'s protocol). Other solvers enter with the
#: plan they return.
CLOSED_LOOP: dict[str, Callable[[Scenario, Mapping[str, Any], int], Any]] = {
    "mpc": _mpc_policy,
    "ppo": _ppo_policy,
}


def entrant_settings(solver: str, settings: Mapping[str, Any]) -> dict[str, Any]:
    """The settings an entrant of a sweep track runs with: its own, or, for ``mpc`` given
    none, the setting chosen for plants that are not the model
    (:data:`~optimizers.solvers.mpc.settings.ROBUST_SETTING`; the solver's own defaults
    are the nominal replanner's). They go into the job, so its rows say what ran."""
    if solver == "mpc" and not settings:
        return dict(ROBUST_SETTING)
    return dict(settings)


def closed_loop_policy(solver: str, scenario: Scenario, settings: Mapping[str, Any], seed: int):
    """The policy of closed-loop entrant ``solver`` (None for a solver that enters with its
    plan); a bad setting is a one-line ``ValueError``."""
    make = CLOSED_LOOP.get(solver)
    return None if make is None else make(scenario, settings, seed)


def run_sweep(scenario: Scenario, spec: SweepSpec, plan_or_policy) -> SweepResult:
    """:func:`ua_env.robustness_sweep` of ``plan_or_policy`` on ``spec``'s grid."""
    return robustness_sweep(plan_or_policy, scenario, criteria=list(spec.criteria),
                            levels=spec.levels, repeats=spec.repeats,
                            seed=spec.seed)  # fmt: skip


def result_fields(result: SweepResult) -> dict[str, Any]:
    """A sweep as a row's ``sweep`` field: mode, seed, overall score, the score per
    criterion and, per criterion, its levels, groups, repeats and the successes per
    (group, level), from which the scores follow (the row check recomputes them)."""
    return {
        "mode": result.mode,
        "seed": result.seed,
        "score": result.score,
        "scores": result.scores,
        "criteria": {
            name: {
                "levels": [float(v) for v in c.levels],
                "groups": list(c.groups),
                "repeats": c.repeats,
                "successes": c.success.sum(axis=2).astype(int).tolist(),
            }
            for name, c in result.criteria.items()
        },
    }


def sweep_row(scenario: Scenario, spec: SweepSpec, plan_or_policy) -> dict[str, Any]:
    """The ``sweep`` field of a row: :func:`result_fields` of the sweep of
    ``plan_or_policy`` (PSC indices, or a policy of :func:`closed_loop_policy`) on
    ``spec``'s grid, with ``seconds``, the sweep's wall time (machine-dependent, not
    checked)."""
    began = time.perf_counter()
    if not callable(plan_or_policy):
        plan_or_policy = [int(g) for g in plan_or_policy]
    result = run_sweep(scenario, spec, plan_or_policy)
    return {**result_fields(result), "seconds": time.perf_counter() - began}


def expected_mode(row: Mapping[str, Any]) -> str:
    """The sweep a row must hold: ``closed-loop`` for a run of a closed-loop entrant, else
    ``open-loop`` (a submission is a plan, whatever its name)."""
    closed = row.get("kind") == "run" and row.get("solver") in CLOSED_LOOP
    return "closed-loop" if closed else "open-loop"


def markdown_table(suite: Suite) -> str:
    """The docs' table of the suite's entries and their grid."""
    lines = ["| id | scenario | obstacles | runs per plan |", "| --- | --- | ---: | ---: |"]
    for e in suite.entries:
        n = e.scenario.n_joints
        runs = sum(len(criterion_groups(c, n)) * len(e.sweep.levels[c]) * e.sweep.repeats[c]
                   for c in e.sweep.criteria)  # fmt: skip
        lines.append(f"| `{e.id}` | {e.scenario.name} | {len(e.scenario.obstacles)} | {runs} |")
    grid = next(iter(suite.entries)).sweep
    lines += ["", "| criterion | levels | repeats |", "| --- | --- | ---: |"]
    lines += [f"| `{c}` | {', '.join(f'{v:g}' for v in grid.levels[c])} | {grid.repeats[c]} |"
              for c in grid.criteria]  # fmt: skip
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    return write_or_table(argv, SUITE_SWEEP, build_sweep_suite, markdown_table,
                          "optimizers.benchmark.suite_robust_v2")  # fmt: skip

if __name__ == "__main__":
    sys.exit(main())
