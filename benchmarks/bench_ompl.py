"""OMPL's control planners against random search and the receding-horizon solver, at equal
budgets.

For every solver and seed: the final score (E when the rollout completes; see
``docs/outcomes.md``), its outcome, the evaluations spent (for the OMPL planners K interval
propagations count as one, see ``optimizers.solvers.ompl_planners``), the evaluations after which
the run had found its final best, the wall time, and for the OMPL planners the planning
runs and how many of them reached the goal. Then, per solver, the median, best and worst
score over the seeds and the mean wall time.

    python benchmarks/bench_ompl.py [--scenario paper] [--budget 2000] [--seeds 3]
        [--solvers ompl-rrt,ompl-kpiece,ompl-est,random,receding]

Needs the ``planning`` extra (``ompl``). The OMPL planners run one interval at a time
(through Python callbacks), so their wall time per evaluation is far above that of the
solvers that play whole sequences in batches; the budgets are equal in evaluations, not in
seconds.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from optimizers import get_solver

DEFAULT_SOLVERS = "ompl-rrt,ompl-kpiece,ompl-est,random,receding"


def best_after(history, score: float) -> int | None:
    """Evaluations after which the run's best first equalled its final ``score``."""
    return next((evals for evals, best in history if best <= score), None)


def run(name: str, scenario: str, budget: int, seeds: int) -> list[tuple[float, float]]:
    """(score, wall seconds) of each seed's run, printed as they finish."""
    rows = []
    for seed in range(seeds):
        start = time.perf_counter()
        result = get_solver(name).solve(scenario, budget=budget, seed=seed)
        seconds = time.perf_counter() - start
        runs = ""
        if "runs" in result.extra and "exact_runs" in result.extra:
            runs = f"  planning runs {result.extra['runs']} ({result.extra['exact_runs']} exact)"
        print(
            f"  {name:12s} seed {seed}  score {result.score:.6g} ({result.outcome.label})  "
            f"evaluations {result.evaluations}, best after "
            f"{best_after(result.history, result.score)}  {seconds:.1f} s{runs}",
            flush=True,
        )
        rows.append((result.score, seconds))
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--budget", type=int, default=2_000, help="evaluations per run")
    parser.add_argument("--seeds", type=int, default=3, help="seeds 0 .. N-1 (default 3)")
    parser.add_argument("--solvers", default=DEFAULT_SOLVERS, help="comma-separated names")
    args = parser.parse_args(argv)
    if args.budget < 2 or args.seeds < 1:
        parser.error("--budget must be at least 2 and --seeds at least 1")
    names = [name for name in args.solvers.split(",") if name]
    print(f"{args.scenario}, budget {args.budget} evaluations, seeds 0-{args.seeds - 1}:")
    summary = {name: run(name, args.scenario, args.budget, args.seeds) for name in names}
    print(f"\n  {'solver':12s} {'median score':>14s} {'best':>14s} {'worst':>14s} {'wall s':>8s}")
    for name, rows in summary.items():
        scores = np.array([score for score, _ in rows])
        seconds = np.mean([s for _, s in rows])
        print(
            f"  {name:12s} {np.median(scores):14.1f} {scores.min():14.1f} "
            f"{scores.max():14.1f} {seconds:8.1f}"
        )


if __name__ == "__main__":
    main()
