"""What a reset of the randomised vector env costs: one new layout per reset row.

    python benchmarks/bench_layouts.py [--rows 32] [--resets 50] [--rounds 3] [--reset-only]

``UnderactuatedAvoidRandom-v0`` draws a new obstacle layout for every sub-env that resets
(:meth:`ua_env.envs.episodes.EpisodeBatch.reset`); in PPO on random layouts a sub-env
resets every ~9 steps, so this is part of every training step. Prints, per layout, the
whole reset, the draw alone (:func:`ua_env.scenarios.layouts.random_layout`), and the
reset's way of putting the layout into its row (its obstacle fields only) against the
general one, :meth:`~ua_env.envs.episodes.EpisodeBatch.set_scenario` (the whole model
compiled and written), timed in the same process, ``--rounds`` rounds each
(docs/rl.md, "Training throughput"), and the load average. ``--reset-only`` times the
reset alone, with nothing but :class:`~ua_env.envs.episodes.EpisodeBatch`, so that it also
runs against an older checkout (``PYTHONPATH=<old tree> python benchmarks/bench_layouts.py
--reset-only``), which is how a change of the reset is measured against the code before it.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from ua_env.envs.episodes import EpisodeBatch
from ua_env.scenarios.layouts import random_layout


def per_layout(seconds: float, count: int) -> str:
    return f"{seconds / count * 1e6:,.0f} us"


def parts_of_a_reset(episodes, count: int, rows: int, rounds: int) -> dict[str, list]:
    """Seconds per round for ``count`` draws, and for writing ``count`` layouts into rows
    both ways, on a batch of their own (set_scenario leaves its rows off the base, which
    the next reset of ``episodes`` would first put back)."""
    from ua_env.physics.model import compile_obstacles
    from ua_env.physics.model_batch import set_row_obstacles

    spare = EpisodeBatch.for_scenario("paper", rows, random_layouts=True)
    base, rng = episodes.scenario, np.random.default_rng(0)
    layouts = [random_layout(base, rng) for _ in range(count)]
    figures = {"draw": [], "obstacles only": [], "set_scenario": []}
    for _ in range(rounds):
        began = time.perf_counter()
        for _ in range(count):
            random_layout(base, rng)
        figures["draw"].append(time.perf_counter() - began)
        began = time.perf_counter()
        for i, layout in enumerate(layouts):
            set_row_obstacles(spare.models, i % rows, compile_obstacles(layout.obstacles))
        figures["obstacles only"].append(time.perf_counter() - began)
        began = time.perf_counter()
        for i, layout in enumerate(layouts):
            spare.set_scenario(i % rows, layout)
        figures["set_scenario"].append(time.perf_counter() - began)
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=32, help="sub-envs (the table's n_envs)")
    parser.add_argument("--resets", type=int, default=50, help="resets of every row per round")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--reset-only", action="store_true", help="time the reset alone")
    args = parser.parse_args()
    if min(args.rows, args.resets, args.rounds) < 1:
        parser.error("--rows, --resets and --rounds must be at least 1")
    print("load average (1, 5, 15 min): {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    episodes = EpisodeBatch.for_scenario("paper", args.rows, random_layouts=True)
    episodes.seed(range(args.rows))
    episodes.reset()  # loads the kernels
    count = args.rows * args.resets
    figures = {"reset": []}
    for _ in range(args.rounds):
        began = time.perf_counter()
        for _ in range(args.resets):
            episodes.reset()
        figures["reset"].append(time.perf_counter() - began)
    if not args.reset_only:
        figures.update(parts_of_a_reset(episodes, count, args.rows, args.rounds))
    print(f"{args.rows} rows x {args.resets} resets x {args.rounds} rounds, per layout "
          "(median of the rounds; range):")  # fmt: skip
    for name, values in figures.items():
        low, high = per_layout(min(values), count), per_layout(max(values), count)
        print(f"    {name:16} {per_layout(statistics.median(values), count):>10} ({low}-{high})")
    if not args.reset_only:
        ratio = statistics.median(figures["set_scenario"]) / statistics.median(
            figures["obstacles only"]
        )
        print(f"    writing a layout's row: set_scenario / obstacles only = {ratio:.1f}x")
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
