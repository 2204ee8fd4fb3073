"""OMPL's control planners against random search and the receding-horizon solver, at equal
budgets, and what one evaluation costs each of them.

For every solver and seed: the final score (E when the rollout completes; see
``docs/outcomes.md``), its outcome, the evaluations spent (for the OMPL planners K interval
propagations count as one, see ``optimizers.solvers.ompl_planners``), the evaluations after which
the run had found its final best, the wall time, and for the OMPL planners the planning
runs and how many of them reached the goal. Then, per solver, the median, best and worst
score over the seeds, the mean wall time, and the cost of one evaluation (wall time /
evaluations over its seeds) with its ratio to one evaluation of ``random`` at the same
budget, measured in this run; and the machine's load average before and after.

    python benchmarks/bench_ompl.py [--scenario paper] [--budget 2000] [--seeds 3]
        [--solvers ompl-rrt,ompl-kpiece,ompl-est,random,receding] [--before]
    python benchmarks/bench_ompl.py --suite ua-bench-v2 --scenario four-segment-physical

``--before`` also runs each OMPL planner on the old propagation path (``stepping =
"advance_states"``: the checked batch function on one row per call, before the lean
:class:`ua_env.rollouts.stepper.IntervalStepper`), listed as ``<name>:before``, so that one
run gives the cost ratio before and after. Every solver runs with one numba thread, as in a
leaderboard worker. Needs the ``planning`` extra (``ompl``).
"""

from __future__ import annotations

import argparse
import os
import time

import numba
import numpy as np

from optimizers import get_solver
from optimizers.benchmark.suite import load_suite

DEFAULT_SOLVERS = "ompl-rrt,ompl-kpiece,ompl-est,random,receding"
#: The suffix of an OMPL planner run on the old propagation path (``--before``).
BEFORE = ":before"


def best_after(history, score: float) -> int | None:
    """Evaluations after which the run's best first equalled its final ``score``."""
    return next((evals for evals, best in history if best <= score), None)


def make_solver(label: str):
    """The solver of a row label: ``name`` or ``name:before`` (the old OMPL path)."""
    if label.endswith(BEFORE):
        return get_solver(label.removesuffix(BEFORE), stepping="advance_states")
    return get_solver(label)


def run(label: str, scenario, budget: int, seeds: int) -> list[tuple[float, float, int]]:
    """(score, wall seconds, evaluations) of each seed's run, printed as they finish."""
    rows = []
    make_solver(label).solve(scenario, budget=2, seed=0)  # compiled code loaded: not timed
    for seed in range(seeds):
        start = time.perf_counter()
        result = make_solver(label).solve(scenario, budget=budget, seed=seed)
        seconds = time.perf_counter() - start
        runs = ""
        if "runs" in result.extra and "exact_runs" in result.extra:
            runs = f"  planning runs {result.extra['runs']} ({result.extra['exact_runs']} exact)"
        print(
            f"  {label:19s} seed {seed}  score {result.score:.6g} ({result.outcome.label})  "
            f"evaluations {result.evaluations}, best after "
            f"{best_after(result.history, result.score)}  {seconds:.1f} s{runs}",
            flush=True,
        )
        rows.append((result.score, seconds, result.evaluations))
    return rows


def load_average() -> str:
    try:
        return " ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:  # pragma: no cover - not on every platform
        return "unknown"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper", help="a scenario, or an id of --suite")
    parser.add_argument("--suite", default=None, help="take --scenario from this suite")
    parser.add_argument("--budget", type=int, default=2_000, help="evaluations per run")
    parser.add_argument("--seeds", type=int, default=3, help="seeds 0 .. N-1 (default 3)")
    parser.add_argument("--solvers", default=DEFAULT_SOLVERS, help="comma-separated names")
    parser.add_argument(
        "--before",
        action="store_true",
        help="also run the OMPL planners on the old propagation path (advance_states)",
    )
    args = parser.parse_args(argv)
    if args.budget < 2 or args.seeds < 1:
        parser.error("--budget must be at least 2 and --seeds at least 1")
    names = [name for name in args.solvers.split(",") if name]
    if "random" not in names:
        names.append("random")  # the reference of the cost ratio
    if args.before:
        names += [name + BEFORE for name in names if name.startswith("ompl-")]
    numba.set_num_threads(1)  # as in a leaderboard worker
    print(f"load average (1, 5, 15 min) at the start: {load_average()}")
    scenario = args.scenario
    if args.suite is not None:
        scenario = load_suite(args.suite)[args.scenario].scenario
    where = args.scenario if args.suite is None else f"{args.suite} {args.scenario}"
    print(f"{where}, budget {args.budget} evaluations, seeds 0-{args.seeds - 1}:")
    summary = {name: run(name, scenario, args.budget, args.seeds) for name in names}
    cost = {
        name: sum(s for _, s, _ in rows) / sum(e for _, _, e in rows)
        for name, rows in summary.items()
    }
    print(
        f"\n  {'solver':19s} {'median score':>14s} {'best':>14s} {'worst':>14s} {'wall s':>8s}"
        f" {'us/eval':>9s} {'x random':>9s}"
    )
    for name, rows in summary.items():
        scores = np.array([score for score, _, _ in rows])
        seconds = np.mean([s for _, s, _ in rows])
        print(
            f"  {name:19s} {np.median(scores):14.1f} {scores.min():14.1f} "
            f"{scores.max():14.1f} {seconds:8.1f} {cost[name] * 1e6:9.0f} "
            f"{cost[name] / cost['random']:9.1f}"
        )
    print(
        f"\n  cost of one evaluation / one evaluation of random (same budget, this run); "
        f"load average at the end: {load_average()}"
    )


if __name__ == "__main__":
    main()
