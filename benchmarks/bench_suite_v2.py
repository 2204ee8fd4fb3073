"""What the default leaderboard of ``ua-bench-v2`` costs: one job per solver and scenario.

Runs each solver of the default leaderboard (every registered solver but ``ppo`` and
``mpc``, the OMPL planners with the leaderboard's wall-time cap) once, seed 0, at the
leaderboard's budget, with one numba thread as the leaderboard's workers have, on every
scenario of the suite (or those given), and prints the wall time of each job and the
estimate of the whole default run: ``--seeds`` seeds of every job, spread over
``--workers`` parallel workers.

    python benchmarks/bench_suite_v2.py
    python benchmarks/bench_suite_v2.py --scenarios first-circle,k50-circle --workers 2

The estimate ignores the workers' start-up and the compile of the kernels (cached on disk
after the first run); the figures depend on the load of the machine.
"""

from __future__ import annotations

import argparse
import time

import numba

from optimizers.benchmark.suite_v2 import SUITE_V2
from optimizers.cli.args import process_count
from optimizers.cli.leaderboard import DEFAULT_BUDGET, DEFAULT_SEEDS, parse_args
from optimizers.solvers.registry import get_solver


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", default=None, help="comma-separated ids (default: all)")
    parser.add_argument("--workers", type=process_count, default=2)
    parser.add_argument("--seeds", type=int, default=DEFAULT_SEEDS)
    args = parser.parse_args()
    board = parse_args(["--suite", SUITE_V2] + (["--scenarios", args.scenarios]
                                                if args.scenarios else []))  # fmt: skip
    numba.set_num_threads(1)
    solvers = board.solvers
    total = 0.0
    print(f"{'scenario':22s}" + "".join(f"{s:>12s}" for s in solvers) + "   (s per job)")
    for entry in board.suite_obj.entries:
        row = []
        for name in solvers:
            started = time.perf_counter()
            get_solver(name, **board.settings[name]).solve(
                entry.scenario, budget=DEFAULT_BUDGET, seed=0
            )
            row.append(time.perf_counter() - started)
        total += sum(row)
        print(f"{entry.id:22s}" + "".join(f"{t:12.1f}" for t in row), flush=True)
    estimate = total * args.seeds / args.workers
    print(
        f"default leaderboard of these {len(board.suite_obj.entries)} scenarios, "
        f"{len(solvers)} solvers, {args.seeds} seeds on {args.workers} workers: "
        f"about {estimate / 60:.1f} min"
    )


if __name__ == "__main__":
    main()
