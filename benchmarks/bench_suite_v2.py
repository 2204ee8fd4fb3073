"""What the default leaderboard of ``ua-bench-v2`` costs: one job per solver and scenario.

Runs each solver of the default leaderboard (every registered solver but ``ppo`` and ``mpc``) once,
seed 0, at the leaderboard's budget of 5 000 evaluations, on every scenario of the suite
(or those given), and prints the wall time of each job and the estimate of the whole
default run: 5 seeds of every job, spread over ``--workers`` parallel workers.

    python benchmarks/bench_suite_v2.py
    python benchmarks/bench_suite_v2.py --scenarios first-circle,k50-circle --workers 2

The estimate ignores the workers' start-up and the compile of the kernels (cached on disk
after the first run); the figures depend on the load of the machine.
"""

from __future__ import annotations

import argparse
import time

from optimizers.registry import available_solvers, get_solver
from optimizers.suite import load_suite
from optimizers.suite_v2 import SUITE_BUDGET, SUITE_V2

SEEDS = 5


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", default=None, help="comma-separated ids (default: all)")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    suite = load_suite(SUITE_V2)
    if args.scenarios:
        suite = suite.select(args.scenarios.split(","))
    solvers = [s for s in available_solvers() if s != "ppo"]
    total = 0.0
    print(f"{'scenario':16s}" + "".join(f"{s:>11s}" for s in solvers) + "   (s per job)")
    for entry in suite.entries:
        row = []
        for name in solvers:
            started = time.perf_counter()
            get_solver(name).solve(entry.scenario, budget=SUITE_BUDGET, seed=0)
            row.append(time.perf_counter() - started)
        total += sum(row)
        print(f"{entry.id:16s}" + "".join(f"{t:11.1f}" for t in row), flush=True)
    estimate = total * SEEDS / args.workers
    print(
        f"default leaderboard of these {len(suite.entries)} scenarios, {len(solvers)} solvers, "
        f"{SEEDS} seeds on {args.workers} workers: about {estimate / 60:.1f} min"
    )


if __name__ == "__main__":
    main()
