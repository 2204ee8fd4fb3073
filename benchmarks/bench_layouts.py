"""What a reset of the randomised envs costs: one new layout per reset.

    python benchmarks/bench_layouts.py [--rows 32] [--resets 50] [--rounds 3] [--reset-only]

``UnderactuatedAvoidRandom-v0`` draws a new obstacle layout for every sub-env that resets
(:meth:`ua_env.envs.episodes.EpisodeBatch.reset`) and at every reset of the scalar env;
in PPO on random layouts a sub-env resets every ~9 steps, so this is part of every
training step. Prints, per layout, the whole reset of the vector env's rows and of the
scalar env, the draw alone (:func:`ua_env.scenarios.layouts.random_layout`), the vector
reset's way of putting the layout into its row (its obstacle fields only) against the
general one, :meth:`~ua_env.envs.episodes.EpisodeBatch.set_scenario` (the whole model
compiled and written), and the scalar env's (:func:`ua_env.physics.model.with_obstacles`)
against compiling the layout's whole model, timed in the same process, ``--rounds``
rounds each (docs/rl.md, "Training throughput"), and the load average. ``--reset-only``
times the two resets alone, with nothing but the public envs, so that it also runs against
an older checkout (``PYTHONPATH=<old tree> python benchmarks/bench_layouts.py
--reset-only``), which is how a change of the reset is measured against the code before it.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import gymnasium as gym
import numpy as np

import ua_env  # noqa: F401  (registers the ids)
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


def scalar_model_parts(env, count: int, rounds: int) -> dict[str, list]:
    """Seconds per round for giving the scalar env ``count`` layouts' models both ways: its
    own (the base model with the layout's obstacle fields) and compiling each whole."""
    from ua_env.physics.model import compile_model, with_obstacles

    rng = np.random.default_rng(1)
    layouts = [random_layout(env.base_scenario, rng) for _ in range(count)]
    base = compile_model(env.base_scenario)
    figures = {"scalar: obstacles only": [], "scalar: compile_model": []}
    for _ in range(rounds):
        began = time.perf_counter()
        for layout in layouts:
            with_obstacles(base, layout.obstacles)
        figures["scalar: obstacles only"].append(time.perf_counter() - began)
        began = time.perf_counter()
        for layout in layouts:
            compile_model(layout)
        figures["scalar: compile_model"].append(time.perf_counter() - began)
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
    env = gym.make("UnderactuatedAvoidRandom-v0").unwrapped
    env.reset(seed=0)
    figures["scalar env reset"] = []
    for _ in range(args.rounds):
        began = time.perf_counter()
        for _ in range(count):
            env.reset()
        figures["scalar env reset"].append(time.perf_counter() - began)
    if not args.reset_only:
        figures.update(parts_of_a_reset(episodes, count, args.rows, args.rounds))
        figures.update(scalar_model_parts(env, count, args.rounds))
    print(f"{args.rows} rows x {args.resets} resets x {args.rounds} rounds, per layout "
          "(median of the rounds; range):")  # fmt: skip
    for name, values in figures.items():
        low, high = per_layout(min(values), count), per_layout(max(values), count)
        print(f"    {name:24} {per_layout(statistics.median(values), count):>10} ({low}-{high})")
    if not args.reset_only:
        ratio = statistics.median(figures["set_scenario"]) / statistics.median(
            figures["obstacles only"]
        )
        print(f"    writing a layout's row: set_scenario / obstacles only = {ratio:.1f}x")
        ratio = statistics.median(figures["scalar: compile_model"]) / statistics.median(
            figures["scalar: obstacles only"]
        )
        print(f"    the scalar env's model: compile_model / obstacles only = {ratio:.1f}x")
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
