"""The receding-horizon solver against the paper's GA, on ``paper`` and ``paper-k50``.

For every scenario and seed: the final E (all runs complete, so E is the score), the
evaluations spent (distinct rollouts, see ``optimizers.solvers.base.Problem.evaluate``), after how
many of them the run had found its final best, and, for ``receding``, the evaluations it
needed to reach the best E of the GA runs on that scenario (the first entry of its history
at or below it; "-" if it never did).

    python benchmarks/bench_receding.py [--seeds 5] [--receding-budget 5000]
        [--ga-budget N] [--scenarios paper,paper-k50]

``--ga-budget`` defaults to the GA's own (population x (generations + 1) = 30 100, the
paper's 100 x 300; repeats are free, so it spends fewer distinct evaluations). Each
receding run takes about 10-30 s per 5 000 evaluations on one core of a quiet machine,
each full GA run 15-40 s.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from optimizers import get_solver
from optimizers.solvers.ga import PAPER_SETTINGS


def first_reaching(history, target: float) -> int | None:
    """Evaluations after which the best score was first at or below ``target``."""
    return next((evals for evals, best in history if best <= target), None)


def run(name: str, scenario: str, seeds: int, budget: int | None) -> list:
    results = []
    for seed in range(seeds):
        start = time.perf_counter()
        settings = PAPER_SETTINGS if name == "ga" else {}  # the paper's GA
        results.append(get_solver(name, **settings).solve(scenario, seed=seed, budget=budget))
        print(
            f"  {name:9s} seed {seed}  E = {results[-1].score:.6g}  "
            f"evaluations {results[-1].evaluations:6d}, its best after "
            f"{first_reaching(results[-1].history, results[-1].score)}  "
            f"({time.perf_counter() - start:.0f} s)",
            flush=True,
        )
    return results


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="seeds 0 .. N-1 (default 5)")
    parser.add_argument("--receding-budget", type=int, default=5_000)
    parser.add_argument("--ga-budget", type=int, default=None, help="default: the GA's own")
    parser.add_argument("--scenarios", default="paper,paper-k50")
    args = parser.parse_args(argv)
    for scenario in args.scenarios.split(","):
        print(f"{scenario}:", flush=True)
        ga = run("ga", scenario, args.seeds, args.ga_budget)
        receding = run("receding", scenario, args.seeds, args.receding_budget)
        ga_best = min(r.score for r in ga)
        for label, results in (("ga", ga), ("receding", receding)):
            scores = np.array([r.score for r in results])
            evals = np.array([r.evaluations for r in results])
            print(
                f"  {label:9s} E mean {scores.mean():.6g} +- {scores.std():.3g} "
                f"(best {scores.min():.6g}, worst {scores.max():.6g}); "
                f"evaluations mean {evals.mean():.0f}"
            )
        reach = [first_reaching(r.history, ga_best * (1 + 1e-12)) for r in receding]
        shown = ", ".join("-" if e is None else str(e) for e in reach)
        print(f"  receding, evaluations to reach the GA's best E {ga_best:.9g}, per seed: {shown}")
        print(f"  receding best / GA best = {min(r.score for r in receding) / ga_best:.4f}\n")


if __name__ == "__main__":
    main()
