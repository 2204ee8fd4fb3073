"""``ua-bench-v3``: every scenario reachable, every reference found by a pool of solvers.

On ``ua-bench-v2`` no solver's best plan ends within 0.05 rad of the goal on any of its 18
scenarios: its best-known values predate the goal rule (docs/outcomes.md, "Reaching the goal").
Every scenario of v3 must pass, from its stored records (:func:`failed_checks`):

1. **feasible**: its best-known plan reaches the goal (completed, final angle error within
   the scenario's ``goal_tolerance``, 0.05 rad) without a collision;
2. **its obstacles matter**: the obstacle-free optimum (the best plan found on the same
   scenario with the obstacles removed) collides, enters the dangerous zone d_r or misses
   the goal when played on the scenario;
3. **random search does not solve it**: ``random`` at the suite budget (5 000 evaluations)
   ends at least 5 % above the best-known E for every seed 0-4.

**References nobody tuned.** The best-known E is the least E of a goal-reaching plan over
a pool: the registered solvers of :data:`POOL` that can run (``receding``, ``ga``,
``annealing``, ``mcts``, ``nevergrad``; :data:`LEFT_OUT` says why the others are not in it),
at the budgets and seeds of :data:`POOL` (and :data:`EXTRA_POOL`'s more seeds on some
scenarios), with no setting changed from its default. Every
run is stored with its date (:class:`~optimizers.benchmark.suite.ReferencePool`), and the
best-known record says which solver, seed and budget found it. When a solver joins the
pool or its defaults change, ``--solvers`` runs only its entries and merges them
(:func:`merge_pool_runs`). Exact branch and bound
(:func:`optimizers.benchmark.branch_and_bound.sequences_within`) then gives a lower bound
wherever it settles a threshold within its limits
(:func:`optimizers.benchmark.goal_bound.lower_bound`). Branch and bound bounds E over
*completed* sequences; the
goal-reaching ones are among them, so that bound holds for them too, and when it
enumerates every completed sequence under a threshold, the least goal-reaching one among
them is the goal-reaching optimum (``scope = "goal-reaching"``): a certificate that the
best known is optimal, or a better sequence (then the best known, solver
``branch_and_bound``).

The scenarios cover what v2 covers: one passive joint first, in the middle and last, two
passive joints on the 4-link arm, circles, a polygon, segments, a moving obstacle, K = 20
(0.5 s intervals) and K = 50 (0.2 s intervals), and both plants. The arm with its passive
joint at the base cannot bring that joint to the paper's goal q_1 = 1 with these gains
(every search ends about 1.1 rad off), so its scenarios have a goal it can reach,
(-0.55, 0.95, 1.0) rad.

    python -m optimizers.benchmark.suite_v3            # rerun the searches, write the file
    python -m optimizers.benchmark.suite_v3 --table    # the docs' table, from the file
    python -m optimizers.benchmark.suite_v3 --new      # search only for scenarios the file lacks
    python -m optimizers.benchmark.suite_v3 --bounds   # the bounds anew, from the stored plans
    python -m optimizers.benchmark.suite_v3 --bounds four-segment      # of these ids only
    python -m optimizers.benchmark.suite_v3 --solvers ga,nevergrad --workers 1
    python -m optimizers.benchmark.suite_v3 --solvers receding --scenarios four-segment \
        --keep-stored                                  # only the runs the pool lacks

The searches run on :data:`WORKERS` processes (``--workers``), each with one numba thread.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import os
import sys
import time
from collections.abc import Callable
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path

from optimizers.benchmark.goal_bound import lower_bound
from optimizers.benchmark.suite import (
    BestKnown,
    LowerBound,
    ObstacleFree,
    RandomSearchCheck,
    Suite,
    SuiteEntry,
    load_suite,
    write_suite,
)
from optimizers.benchmark.suite_v2 import (
    RANDOM_SEEDS,
    SUITE_BUDGET,
    CheckFailed,
    obstacle_free,
)
from optimizers.benchmark.suite_v3_parts import (
    FIRST_GOAL,
    LEFT_OUT,
    NOT_BUILT,
    SUITE_V3,
    SUITE_V3_VERSION,
    best_known_of,
    failed_checks,
    markdown_table,
    pool_seeds,
    reference_pool_of,
    scenarios_v3,
    summary_line,
    v3_scenarios,
)
from optimizers.solvers.registry import available_solvers, solver_class
from ua_env.rollouts.simulate import simulate
from ua_env.scenarios.scenario import Scenario

__all__ = [
    "EXTRA_POOL",
    "FIRST_GOAL",
    "LEFT_OUT",
    "NOT_BUILT",
    "POOL",
    "SUITE_V3",
    "merge_pool_runs",
    "build_suite_v3",
    "failed_checks",
    "lower_bound",
    "markdown_table",
    "pool_runs",
    "rebound_suite",
    "scenarios_v3",
    "v3_scenarios",
]

#: The reference pool: (solver, budget, seeds). A solver the registry lacks, or whose
#: optional dependency is missing, is left out when the suite is built (the file records
#: the runs that were made).
POOL: tuple[tuple[str, int, tuple[int, ...]], ...] = (
    ("receding", 10_000, (0, 1)),
    ("ga", 10_000, (0, 1)),
    ("annealing", 5_000, (0,)),
    ("mcts", 5_000, (0,)),
    ("nevergrad", 5_000, (0,)),
)
#: More runs beside POOL's on some scenarios, id -> (solver, budget, seeds): ``receding``
#: seeds 0-4 where branch and bound certified nothing; on ``four-segment``, where board runs
#: of ``nevergrad`` and ``annealing`` beat the pool, theirs too (docs/suites.md).
EXTRA_POOL: dict[str, tuple[tuple[str, int, tuple[int, ...]], ...]] = {
    "four-segment": (("receding", 10_000, (2, 3, 4)), ("nevergrad", 5_000, (1, 2, 3, 4)),
                     ("annealing", 5_000, (1, 2, 3, 4))),  # fmt: skip
    "middle-circle-physical": (("receding", 10_000, (2, 3, 4)),),
    "k50-passage-physical": (("receding", 10_000, (2, 3, 4)),),
}
#: The obstacle-free optimum (shared by the scenarios on one arm, plant and grid).
FREE_SOLVER, FREE_BUDGET, FREE_SEEDS = "receding", 5_000, (0,)
#: Worker processes for the searches (the machine has 2 cores).
WORKERS = 2



# --- The searches --------------------------------------------------------------------


def pool_runs(scenario_id: str | None = None) -> list[tuple[str, int, int]]:
    """The runs of :data:`POOL` (and of ``EXTRA_POOL[scenario_id]``) that this installation
    can make: (solver, budget, seed)."""
    names = set(available_solvers())
    runs = []
    for solver, budget, seeds in POOL + EXTRA_POOL.get(scenario_id, ()):
        if solver not in names:
            continue
        try:
            solver_class(solver)()
        except ImportError:  # an optional dependency is missing
            continue
        runs += [(solver, budget, seed) for seed in seeds]
    return runs


def _init_worker() -> None:
    try:
        import numba

        numba.set_num_threads(1)
    except (ImportError, ValueError):
        pass


def _pool(workers: int) -> Executor:
    """``workers`` processes for the searches; one worker runs in this process (a thread),
    so that a caller's process is never forked with its threads and signal handlers."""
    if workers == 1:
        return ThreadPoolExecutor(1, initializer=_init_worker)
    return ProcessPoolExecutor(workers, initializer=_init_worker)


def _run(job: tuple[str, Scenario, str, int, int]) -> dict:
    """One search: what the build stores of it (run in a worker process)."""
    from optimizers.solvers.registry import get_solver

    key, scenario, solver, budget, seed = job
    started = time.perf_counter()
    result = get_solver(solver).solve(scenario, budget=budget, seed=seed)
    return {
        "key": key,
        "solver": solver,
        "budget": budget,
        "seed": seed,
        "score": float(result.score),
        "energy": float(result.energy),
        "reached": bool(result.rollout.reached_goal),
        "final_error": float(result.rollout.max_angle_error),
        "sequence": tuple(int(g) for g in result.sequence),
        "seconds": time.perf_counter() - started,
    }


def _bound_job(job: tuple[str, Scenario, BestKnown, str]):
    key, scenario, best, date = job
    started = time.perf_counter()
    bound, best = lower_bound(scenario, best, date)
    return key, bound, best, time.perf_counter() - started


def _bounds(executor, jobs, log) -> dict[str, tuple[LowerBound | None, BestKnown]]:
    """Each job's (key, scenario, best known, date) bounded on ``executor``: key -> (lower
    bound, best known, replaced if branch and bound met a better one), each logged."""
    found = {}
    for key, bound, best, seconds in executor.map(_bound_job, jobs):
        found[key] = bound, best
        log(f"  bound:{key:26s} {'-' if bound is None else f'{bound.energy:.6g}'} "
            f"({seconds:.0f} s)")
    return found


def _free_key(scenario: Scenario) -> Scenario:
    """The same arm, plant, grid and cost: the same obstacle-free problem, whatever the name."""
    return dataclasses.replace(obstacle_free(scenario), name="free", description="")


def _best_reaching(runs: list[dict], what: str) -> dict:
    reaching = [r for r in runs if r["reached"]]
    if not reaching:
        closest = min(r["final_error"] for r in runs)
        raise CheckFailed(f"{what}: no run reached the goal (closest {closest:.3f} rad)")
    return min(reaching, key=lambda r: (r["energy"], r["solver"], r["seed"]))


def build_suite_v3(
    *,
    previous: Suite | None = None,
    only_new: bool = False,
    log: Callable[[str], None] = print,
    workers: int = WORKERS,
) -> tuple[Suite, dict[str, list[str]]]:
    """Search and check every scenario of :func:`v3_scenarios`; returns the suite of those
    that pass and, for those that do not, what failed (they are left out of the file).

    ``only_new``: keep the stored records of every scenario of ``previous`` whose contents
    did not change, and search only for the others."""
    date = datetime.date.today().isoformat()
    built = scenarios_v3().entries
    kept: dict[str, SuiteEntry] = {}
    if only_new and previous is not None:
        for entry in built:
            if entry.id in previous.ids() and previous[entry.id].scenario == entry.scenario:
                kept[entry.id] = dataclasses.replace(previous[entry.id], purpose=entry.purpose)
    todo = [e for e in built if e.id not in kept]
    runs = pool_runs()
    log(f"pool: {', '.join(f'{s} {b} seed {d}' for s, b, d in runs)}; {len(todo)} scenario(s)")
    frees: dict[Scenario, str] = {}
    jobs = []
    for entry in todo:
        key = _free_key(entry.scenario)
        if key not in frees:
            frees[key] = entry.id
            jobs += [(f"free:{entry.id}", obstacle_free(entry.scenario), FREE_SOLVER,
                      FREE_BUDGET, s) for s in FREE_SEEDS]  # fmt: skip
        jobs += [(f"pool:{entry.id}", entry.scenario, s, b, d) for s, b, d in pool_runs(entry.id)]
        jobs += [(f"random:{entry.id}", entry.scenario, "random", SUITE_BUDGET, s)
                 for s in RANDOM_SEEDS]  # fmt: skip
    started = time.perf_counter()
    results = _searches(jobs, workers, log)
    with _pool(workers) as executor:
        bests: dict[str, BestKnown] = {}
        failures: dict[str, list[str]] = {}
        for entry in todo:
            try:
                best = _best_reaching(results[f"pool:{entry.id}"], entry.id)
            except CheckFailed as exc:
                failures[entry.id] = [str(exc)]
                continue
            pool = reference_pool_of(results[f"pool:{entry.id}"], date)
            bests[entry.id] = best_known_of(best, pool, date)
        bound_jobs = [(e.id, e.scenario, bests[e.id], date) for e in todo if e.id in bests]
        bounds = {}
        for key, (bound, best) in _bounds(executor, bound_jobs, log).items():
            bounds[key], bests[key] = bound, best
    entries = []
    for entry in built:
        if entry.id in kept:
            checked = kept[entry.id]
        elif entry.id in failures:
            continue
        else:
            checked = _assemble(entry, results, frees, bests[entry.id], bounds[entry.id], date)
        problems = failed_checks(checked)
        log(summary_line(checked) + (f"  LEFT OUT: {'; '.join(problems)}" if problems else ""))
        if problems:
            failures[entry.id] = problems
        else:
            entries.append(checked)
    log(f"searches and bounds took {time.perf_counter() - started:.0f} s")
    return Suite(SUITE_V3, SUITE_V3_VERSION, tuple(entries)), failures


def rebound_suite(
    suite: Suite,
    ids: list[str] | None = None,
    *,
    log: Callable[[str], None] = print,
    workers: int = WORKERS,
) -> Suite:
    """``suite`` with the lower bound of every entry (of ``ids`` only, if given) computed
    anew from its best-known plan (:func:`~optimizers.benchmark.goal_bound.lower_bound`;
    the best known becomes branch and bound's if it met a better goal-reaching sequence);
    the searches are not rerun."""
    date = datetime.date.today().isoformat()
    jobs = [(e.id, e.scenario, e.best_known, date) for e in suite.entries
            if ids is None or e.id in ids]  # fmt: skip
    entries = {e.id: e for e in suite.entries}
    with _pool(workers) as executor:
        for key, (bound, best) in _bounds(executor, jobs, log).items():
            entries[key] = dataclasses.replace(entries[key], lower_bound=bound, best_known=best)
    return dataclasses.replace(suite, entries=tuple(entries[e.id] for e in suite.entries))


def merge_pool_runs(
    suite: Suite,
    solvers: list[str],
    *,
    ids: list[str] | None = None,
    keep_stored: bool = False,
    log: Callable[[str], None] = print,
    workers: int = WORKERS,
) -> tuple[Suite, list[str]]:
    """``suite`` with the pool's runs of ``solvers`` (:func:`pool_runs`) made anew on every
    scenario (of ``ids`` only, if given) and merged into its reference pools, and the ids
    whose best known moved. The stored runs of those solvers (of older defaults, budgets or
    seeds) are replaced, every other run is kept as it is, with its date. ``keep_stored``:
    a run the pool already holds (same solver, budget and seed) is kept and not made again,
    so only seeds added to the pool run (for a solver whose defaults did not change).

    Where a new run reaches the goal below the best-known E, it becomes the best known;
    the lower bounds of those ids are then stale (their thresholds are fractions of the best
    known: :func:`rebound_suite`). A best known whose run would be made anew cannot be
    replaced this way (the pool keeps no plans): that needs a full rebuild."""
    date = datetime.date.today().isoformat()
    entries = [e for e in suite.entries if ids is None or e.id in ids]
    todo = {e.id: [r for r in pool_runs(e.id) if r[0] in solvers] for e in entries}
    if missing := sorted(set(solvers) - {r[0] for runs in todo.values() for r in runs}):
        raise CheckFailed(f"not in POOL or not installed here: {', '.join(missing)}")
    for entry in entries:
        old = entry.reference_pool
        if keep_stored:
            stored = set(zip(old.solvers, old.budgets, old.seeds, strict=True))
            todo[entry.id] = [r for r in todo[entry.id] if r not in stored]
        elif entry.best_known.solver in solvers:
            raise CheckFailed(f"{entry.id}: its best known is {entry.best_known.solver}'s, "
                              "whose runs would be replaced: rebuild the suite")  # fmt: skip
    log(f"pool runs of {', '.join(solvers)} on {len(entries)} scenario(s): "
        f"{sum(map(len, todo.values()))} run(s)")  # fmt: skip
    jobs = [(f"pool:{e.id}", e.scenario, s, b, d) for e in entries for s, b, d in todo[e.id]]
    results = _searches(jobs, workers, log)
    merged, moved = {e.id: e for e in suite.entries}, []
    for entry in entries:
        new = [dict(r, date=date) for r in results.get(f"pool:{entry.id}", [])]
        made = {(r["solver"], r["budget"], r["seed"]) for r in new}
        old = entry.reference_pool
        kept = [
            {"solver": s, "budget": b, "seed": d, "score": c, "final_error": f, "seconds": t,
             "date": day}
            for s, b, d, c, f, t, day in zip(old.solvers, old.budgets, old.seeds, old.scores,
                                             old.final_errors, old.seconds, old.run_dates(),
                                             strict=True)
            if s not in solvers or (keep_stored and (s, b, d) not in made)
        ]  # fmt: skip
        pool = reference_pool_of(kept + new, old.date)
        best = entry.best_known
        reaching = [r for r in new if r["reached"]]
        found = min(reaching, key=lambda r: (r["energy"], r["solver"], r["seed"]), default=None)
        if found is not None and found["energy"] < best.energy * (1 - 1e-12):
            best = best_known_of(found, pool, date)
            moved.append(entry.id)
        elif best.solver != "branch_and_bound":  # the finder's seeds in the merged pool
            best = dataclasses.replace(best, seeds=pool_seeds(pool, best.solver))
        merged[entry.id] = dataclasses.replace(entry, reference_pool=pool, best_known=best)
        log(f"{entry.id:24s} best E {best.energy:.6g} ({best.solver} seed {best.seed})"
            + (f", was {entry.best_known.energy:.6g}" if entry.id in moved else ""))
    return dataclasses.replace(suite, entries=tuple(merged[e.id] for e in suite.entries)), moved


def _searches(jobs: list[tuple], workers: int, log: Callable[[str], None]) -> dict:
    """The jobs of :func:`_run` on ``workers`` processes, the longest first (so that the
    workers end together), each logged: key -> the records of its runs."""
    jobs = sorted(jobs, key=lambda j: -j[3] * j[1].n_joints)
    started = time.perf_counter()
    results: dict[str, list[dict]] = {}
    with _pool(workers) as executor:
        for done in executor.map(_run, jobs):
            results.setdefault(done["key"], []).append(done)
            log(f"  {done['key']:32s} {done['solver']:10s} {done['budget']:6d} seed "
                f"{done['seed']}: score {done['score']:.6g}, error {done['final_error']:.3f} "
                f"rad ({done['seconds']:.0f} s; {time.perf_counter() - started:.0f} s in all)")
    return results


def _assemble(entry, results, frees, best, bound, date) -> SuiteEntry:
    scenario = entry.scenario
    reference = reference_pool_of(results[f"pool:{entry.id}"], date)
    free_runs = results[f"free:{frees[_free_key(scenario)]}"]
    free_best = min(free_runs, key=lambda r: r["score"])
    played = simulate(scenario, free_best["sequence"])
    free = ObstacleFree(
        free_best["energy"], free_best["sequence"], FREE_SOLVER, FREE_BUDGET, FREE_SEEDS,
        played.outcome.label, float(played.min_clearance),
        final_error=float(played.max_angle_error),
    )  # fmt: skip
    rnd = sorted(results[f"random:{entry.id}"], key=lambda r: r["seed"])
    random_search = RandomSearchCheck(
        SUITE_BUDGET, tuple(r["seed"] for r in rnd), tuple(r["score"] for r in rnd)
    )
    return dataclasses.replace(
        entry, best_known=best, lower_bound=bound, obstacle_free=free,
        random_search=random_search, reference_pool=reference,
    )  # fmt: skip


def _names(text: str) -> list[str]:
    names = [n for n in text.split(",") if n]
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated names, got {text!r}")
    return names


def main(argv: list[str] | None = None) -> int:
    """The searches and the file (see the module docstring); exit 2 on bad arguments."""
    from optimizers.common.arguments import OneLineErrorParser, process_count

    parser = OneLineErrorParser(
        prog="python -m optimizers.benchmark.suite_v3",
        description="Build ua-bench-v3 (every search), or update its stored file.",
    )
    what = parser.add_mutually_exclusive_group()
    what.add_argument("--table", action="store_true", help="print the docs' table of the file")
    what.add_argument("--new", action="store_true",
                      help="search only for the scenarios the file does not hold as they are")
    what.add_argument("--bounds", nargs="?", const="", metavar="IDS", default=None,
                      help="compute the lower bounds anew (of the comma-separated IDS only)")
    what.add_argument("--solvers", type=_names, metavar="NAMES",
                      help="run POOL's entries of these solvers anew and merge them into "
                      "the stored pools (their old runs replaced)")  # fmt: skip
    parser.add_argument("--scenarios", type=_names, metavar="IDS",
                        help="with --solvers: merge into these scenarios only")
    parser.add_argument("--keep-stored", action="store_true",
                        help="with --solvers: keep the runs the pools hold, make only new ones")
    parser.add_argument("--workers", type=process_count, default=WORKERS,
                        help=f"worker processes (default {WORKERS})")  # fmt: skip
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    target = Path(__file__).parent / "suites" / f"{SUITE_V3}.toml"
    if args.table:
        print(markdown_table(load_suite(target)), end="")
        return 0
    previous = load_suite(target) if target.is_file() else None
    if previous is None and (args.bounds is not None or args.solvers):
        parser.error(f"{target} does not exist: build it first")
    if (args.scenarios or args.keep_stored) and not args.solvers:
        parser.error("--scenarios and --keep-stored go with --solvers")
    ids = [] if not args.bounds else _names(args.bounds)
    for option, names in (("--bounds", ids), ("--scenarios", args.scenarios or [])):
        if unknown := sorted(set(names) - set(previous.ids() if previous else ())):
            parser.error(f"{option}: no scenario {', '.join(unknown)} in {target.name}")
    started = time.perf_counter()
    failures: dict[str, list[str]] = {}
    if args.bounds is not None:
        suite = rebound_suite(previous, ids or None, workers=args.workers)
    elif args.solvers:
        try:
            suite, moved = merge_pool_runs(previous, args.solvers, ids=args.scenarios,
                                           keep_stored=args.keep_stored, workers=args.workers)
        except CheckFailed as exc:
            parser.error(str(exc))
        if moved:  # the bounds' thresholds are fractions of the best known
            suite = rebound_suite(suite, moved, workers=args.workers)
        for entry in suite.entries:
            if problems := failed_checks(entry):
                failures[entry.id] = problems
        if failures:  # a merge only lowers best-known values: never expected
            suite = dataclasses.replace(suite, entries=())
            print("not written: a merged scenario fails its checks", file=sys.stderr)
    else:
        suite, failures = build_suite_v3(previous=previous, only_new=args.new,
                                         workers=args.workers)  # fmt: skip
    for sid, problems in failures.items():
        print(f"left out {sid}: {'; '.join(problems)}", file=sys.stderr)
    if not suite.entries:
        print("not written: no scenario passed", file=sys.stderr)
        return 1
    print(f"wrote {write_suite(suite, target)} ({len(suite.entries)} scenarios, "
          f"{time.perf_counter() - started:.0f} s, load average "
          f"{', '.join(f'{x:.1f}' for x in os.getloadavg())})")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
