"""The scenarios of ``ua-bench-v3``, the checks its stored records must pass, and the
docs' table of them.

:mod:`optimizers.benchmark.suite_v3` searches and checks them, builds the file and prints
the table (``--table``); see it for the suite's rules.
"""

from __future__ import annotations

import dataclasses

from optimizers.benchmark.suite import BestKnown, ReferencePool, Suite, SuiteEntry
from optimizers.benchmark.suite_parts import (
    arm_variant,
    square,
    thousands,
    variant,
    with_physical_twins,
)
from optimizers.benchmark.suite_v2 import MIN_RANDOM_GAP
from ua_env.scenarios.scenario import Circle, Motion, Scenario, Segment

__all__ = [
    "FIRST_GOAL",
    "LEFT_OUT",
    "NOT_BUILT",
    "SUITE_V3",
    "SUITE_V3_VERSION",
    "best_known_of",
    "failed_checks",
    "markdown_table",
    "pool_seeds",
    "reference_pool_of",
    "scenarios_v3",
    "summary_line",
    "v3_scenarios",
]

SUITE_V3 = "ua-bench-v3"
SUITE_V3_VERSION = 3
#: Scenarios of :func:`v3_scenarios`' table that the builder no longer tries, and why
#: (what the build of 2026-12-23 printed when it left them out).
NOT_BUILT = {
    "first-circle": "no run of the pool reached the goal (closest 0.26 rad): near the "
    "obstacle the paper model's virtual force pushes the passive base joint, which nothing "
    "brings back; its physical twin is in the suite",
    "first-polygon": "as first-circle",
    "k50-passage": "random search ends only 1.2 % above the best known",
}
#: Registered solvers left out of the pool, and why.
LEFT_OUT = {
    "optuna-tpe": "its sampler refits to every trial told: 200 evaluations took 11-18 s on "
    "the loaded build machine, so the pool's budgets would take hours",
    "random": "the random-search check runs it at the suite budget",
    "constant": "a baseline of 3-6 sequences",
    "mpc": "not a budgeted search over sequences of the scenario's plant",
    "ppo": "needs a trained policy",
    "ompl-rrt": "stopped by its wall-time cap long before its budget",
    "ompl-kpiece": "as ompl-rrt",
    "ompl-est": "as ompl-rrt",
}
#: The goal of the arm with its passive joint first (see the module docstring).
FIRST_GOAL = (-0.55, 0.95, 1.0, 0.0, 0.0, 0.0)


# --- The scenarios -------------------------------------------------------------------


def v3_scenarios() -> list[tuple[str, str, Scenario]]:
    """The scenarios of ``ua-bench-v3`` as ``(id, purpose, scenario)``, in the suite's order.

    Obstacles are placed by hand on or beside the path of the obstacle-free optimum of
    their arm (positions in m), clear of the start and goal configurations by more than
    d_r; ``<id>-physical`` is the same arm and obstacles with ``plant = "physical"``.
    """
    last = arm_variant("paper")
    first = dataclasses.replace(arm_variant("paper", passive=(0,)), goal=FIRST_GOAL)
    middle = arm_variant("paper", passive=(1,))
    four = arm_variant("four-link")
    k50 = arm_variant("paper-k50")
    passage = (Circle((0.5, 0.55), 0.05), Circle((0.30, 0.80), 0.05))
    table = [
        ("first-circle", "passive joint first (at the base)", first,
         [Circle((0.62, -0.16), 0.047)]),
        ("first-polygon", "passive joint first; a polygon", first,
         [square((0.665, -0.145), 0.04)]),
        ("middle-circle", "passive joint in the middle", middle,
         [Circle((0.30, 0.62), 0.06)]),
        ("last-passage", "passive joint last; a narrow passage between two circles, and a "
         "third circle beside the goal", last,
         [Circle((0.62, 0.42), 0.05), Circle((0.42, 0.70), 0.05), Circle((-0.35, 0.70), 0.05)]),
        ("last-crossing", "passive joint last; a circle moving across the path", last,
         [Circle((0.0, 0.70), 0.06, motion=Motion(kind="linear", velocity=(0.15, 0.0)))]),
        ("last-polygon", "passive joint last; a square below the arm that blocks its "
         "downward swing", last, [square((0.568, -0.19), 0.04)]),
        ("four-segment", "two passive joints on a 4-link arm; a segment (capsule)", four,
         [Segment((0.35, -0.16), (0.55, -0.20), 0.02)]),
        ("k50-passage", "K = 50; a narrow passage between two circles", k50, passage),
    ]  # fmt: skip
    table = with_physical_twins(table, {"first-circle", "first-polygon", "middle-circle",
                                        "k50-passage"})  # fmt: skip
    table = [row for row in table if row[0] not in NOT_BUILT]
    return [
        (sid, purpose, variant(sid, base, f"ua-bench-v3: {purpose}.", obstacles))
        for sid, purpose, base, obstacles in table
    ]


def scenarios_v3(ids: list[str] | None = None) -> Suite:
    """The suite's scenarios without their records (those of ``ids`` only, if given)."""
    entries = [
        SuiteEntry(i, s, purpose=p) for i, p, s in v3_scenarios() if ids is None or i in ids
    ]
    return Suite(SUITE_V3, SUITE_V3_VERSION, tuple(entries))


# --- The table -----------------------------------------------------------------------


def markdown_table(suite: Suite) -> str:
    """The docs' table of the suite (docs/suites.md), from its stored records."""
    lines = [
        "| id | what it tests | K | plant | best-known E | found by (solver, seed, budget) | "
        "lower bound | gap | final error [rad] | obstacle-free optimum on the scenario | "
        "random search |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for e in suite.entries:
        best, free, bound = e.best_known, e.obstacle_free, e.lower_bound
        if best.solver == "branch_and_bound":
            source = "branch and bound"
        else:
            source = f"{best.solver}, {best.seed}, {thousands(best.budget)}"
        if bound is None:
            proven, gap = "-", "-"
        elif bound.optimal and bound.energy >= best.energy * (1 - 1e-9):
            proven, gap = thousands(bound.energy), "certified"
        else:
            proven, gap = thousands(bound.energy), f"{100 * (best.energy / bound.energy - 1):.1f} %"
        if free.outcome != "completed":
            met = free.outcome
        else:
            met = f"{free.min_clearance:.3f} m, {free.final_error:.3f} rad off"
        lines.append(
            f"| `{e.id}` | {e.purpose} | {e.scenario.n_intervals} | {e.scenario.plant} | "
            f"{thousands(best.energy)} | {source} | {proven} | {gap} | {best.final_error:.4f} | "
            f"{met} | +{_pct(e.random_search.gap(best.energy))} |"
        )
    return "\n".join(lines) + "\n"


def _pct(gap: float) -> str:
    return f"{100 * gap:,.0f} %".replace(",", " ") if gap >= 10 else f"{100 * gap:.1f} %"


def failed_checks(entry: SuiteEntry) -> list[str]:
    """What keeps ``entry`` out of the suite, from its stored records (empty: it passes)."""
    best, free, rnd = entry.best_known, entry.obstacle_free, entry.random_search
    if free is None or best is None or rnd is None or entry.reference_pool is None:
        return ["records missing"]
    problems = []
    tol, d_r = entry.scenario.goal_tolerance, entry.scenario.vsdm.danger_distance
    if best.final_error is None or not best.final_error <= tol:
        problems.append(f"infeasible: the best-known plan ends {best.final_error} rad off")
    free_misses = free.final_error is None or not free.final_error <= tol
    if free.outcome == "completed" and not free.min_clearance < d_r and not free_misses:
        problems.append(
            f"obstacles do not matter: the obstacle-free optimum completes with clearance "
            f"{free.min_clearance:.4f} m >= d_r = {d_r} m and reaches the goal"
        )
    gap = rnd.gap(best.energy)
    if gap < MIN_RANDOM_GAP:
        problems.append(f"random search ends only {100 * gap:.1f} % above the best known")
    if entry.lower_bound is not None and entry.lower_bound.energy > best.energy * (1 + 1e-9):
        problems.append("the lower bound exceeds the best known")
    return problems


def summary_line(entry: SuiteEntry) -> str:
    best, free = entry.best_known, entry.obstacle_free
    bound = "-" if entry.lower_bound is None else f"{entry.lower_bound.energy:.6g}"
    gap = entry.random_search.gap(best.energy)
    return (
        f"{entry.id:24s} best E {best.energy:.6g} ({best.solver} seed {best.seed}, error "
        f"{best.final_error:.3f}; bound {bound}), obstacle-free optimum {free.outcome} at "
        f"{free.min_clearance:+.3f} m, error {free.final_error:.3f}, random +{100 * gap:.1f} %"
    )


# --- The pool's records ---------------------------------------------------------------


def pool_seeds(pool: ReferencePool, solver: str) -> tuple[int, ...]:
    """The seeds of ``solver``'s runs in ``pool``."""
    return tuple(d for s, d in zip(pool.solvers, pool.seeds, strict=True) if s == solver)


def best_known_of(run: dict, pool: ReferencePool, date: str) -> BestKnown:
    """The best-known record of the pool's goal-reaching ``run``."""
    return BestKnown(run["energy"], run["sequence"], run["solver"], run["budget"],
                     pool_seeds(pool, run["solver"]), date, seed=run["seed"],
                     final_error=run["final_error"])  # fmt: skip


def reference_pool_of(runs: list[dict], date: str) -> ReferencePool:
    """The pool record of ``runs`` (each with its ``date``, else ``date``), by solver and seed."""
    runs = sorted(runs, key=lambda r: (r["solver"], r["seed"], r["budget"]))
    return ReferencePool(
        tuple(r["solver"] for r in runs), tuple(r["budget"] for r in runs),
        tuple(r["seed"] for r in runs), tuple(r["score"] for r in runs),
        tuple(r["final_error"] for r in runs), tuple(round(r["seconds"], 1) for r in runs),
        date, tuple(r.get("date", date) for r in runs),
    )  # fmt: skip
