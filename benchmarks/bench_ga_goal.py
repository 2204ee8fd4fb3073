"""Does a solver reach the goal? Its defaults against a baseline's settings, at one budget.

For every scenario, every seed: one run of ``--solver`` (default ``ga``) at its defaults
with ``--settings`` applied (``new``) and one at its baseline settings (``old``: for the GA
the paper's, :data:`optimizers.solvers.ga.PAPER_SETTINGS`, the defaults before issue 26;
for every other solver its defaults as they are), both at ``--budget`` evaluations (the
board's 5 000), in this process. Prints,
per scenario, how many runs of each reached the goal (final max_i |q_i - q_d,i| within
the scenario's ``goal_tolerance``, no failure), the mean E of the runs that reached it, the
load (``uptime``) and the ratio of the two variants' wall times.

    python benchmarks/bench_ga_goal.py                          # ua-bench-v3, seeds 0-4
    python benchmarks/bench_ga_goal.py --set outside --seeds 1  # scenarios outside the suite
    python benchmarks/bench_ga_goal.py --only new --scenarios four-segment
    python benchmarks/bench_ga_goal.py --settings '{"restart_after": null}'
    python benchmarks/bench_ga_goal.py --only new --first-seed 100 --seeds 10  # validation
    python benchmarks/bench_ga_goal.py --solver nevergrad --settings '{"restart_after": 1000}'

Candidate defaults are compared on validation data only: seeds from 100 up
(``--first-seed``) or ``--set outside``, never the board's seeds 0-4 on its scenarios.

``--set outside``: scenarios that are not on the board and whose reference plan reaches
the goal: the first ``--layouts`` (10) layouts of the validation set of
``UnderactuatedAvoidRandom-v0`` (each with a goal-reaching plan found by
:mod:`optimizers.benchmark.layout_feasibility`), and the ``ua-bench-v1`` and
``ua-bench-v2`` scenarios whose best-known plan reaches the goal when replayed here.
``--settings`` overrides constructor arguments of the ``new`` variant (to compare
candidate defaults); an unknown ``--solver`` or a setting it refuses is one line, exit 2.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

from optimizers.benchmark.layout_feasibility import load_feasibility
from optimizers.benchmark.suite import load_suite
from optimizers.solvers.ga import PAPER_SETTINGS
from optimizers.solvers.registry import get_solver
from ua_env import simulate
from ua_env.scenarios.layouts import seeded_layout
from ua_env.scenarios.scenario import load_scenario


def board_scenarios(ids: list[str] | None) -> list[tuple[str, object]]:
    """The ``ua-bench-v3`` scenarios (those of ``ids``; KeyError naming an unknown one)."""
    suite = load_suite("ua-bench-v3")
    suite = suite.select(ids) if ids else suite
    return [(e.id, e.scenario) for e in suite.entries]


def outside_scenarios(layouts: int) -> list[tuple[str, object]]:
    """Validation layouts and the v1/v2 scenarios whose best-known plan reaches the goal."""
    chosen = []
    base = load_scenario("paper")
    for seed in load_feasibility("validation").feasible_seeds()[:layouts]:
        chosen.append((f"validation-{seed}", seeded_layout(base, seed)))
    for name in ("ua-bench-v1", "ua-bench-v2"):
        for entry in load_suite(name).entries:
            best = entry.best_known
            if best is not None and simulate(entry.scenario, best.sequence).reached_goal:
                chosen.append((f"{name[-2:]}:{entry.id}", entry.scenario))
    return chosen


#: The ``old`` variant's settings of a solver: its defaults (no override), but for the GA.
BASELINES = {"ga": PAPER_SETTINGS}


def run(
    solver: str, settings: dict, scenario, seed: int, budget: int
) -> tuple[bool, float, float]:
    start = time.perf_counter()
    result = get_solver(solver, **settings).solve(scenario, seed=seed, budget=budget)
    return bool(result.rollout.reached_goal), result.energy, time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--solver", default="ga", help="a registered solver (default ga)")
    parser.add_argument("--set", choices=("board", "outside"), default="board")
    parser.add_argument("--scenarios", help="comma-separated ids (of --set board)")
    parser.add_argument("--seeds", type=int, default=5, help="how many seeds")
    parser.add_argument("--first-seed", type=int, default=0, help="the first seed")
    parser.add_argument("--budget", type=int, default=5_000)
    parser.add_argument("--layouts", type=int, default=10)
    parser.add_argument("--only", choices=("new", "old"), help="run one variant only")
    parser.add_argument("--settings", default="{}", help="JSON overrides of the new defaults")
    args = parser.parse_args(argv)
    try:
        get_solver(args.solver)
    except (KeyError, ImportError) as exc:
        parser.error(f"--solver: {exc.args[0]}")
    try:
        overrides = json.loads(args.settings)
        get_solver(args.solver, **overrides)
    except (ValueError, TypeError) as exc:
        parser.error(f"--settings: {exc}")
    if args.set == "board":
        ids = args.scenarios.split(",") if args.scenarios else None
        try:
            scenarios = board_scenarios(ids)
        except KeyError as exc:
            parser.error(f"--scenarios: {exc.args[0]}")
    else:
        scenarios = outside_scenarios(args.layouts)
    variants = {"old": dict(BASELINES.get(args.solver, {})), "new": overrides}
    if args.only:
        variants = {args.only: variants[args.only]}
    print(f"load before: {os.getloadavg()[0]:.2f} (1-min average); budget {args.budget}, "
          f"seeds {args.first_seed}-{args.first_seed + args.seeds - 1}, {args.solver}: "
          f"new = defaults + {overrides}, old = defaults + {variants.get('old', {})}")  # fmt: skip
    walls = dict.fromkeys(variants, 0.0)
    header = "| scenario | " + " | ".join(f"{v}: reached | {v}: mean E reached" for v in variants)
    rows, totals = [], dict.fromkeys(variants, 0)
    for sid, scenario in scenarios:
        cells = []
        for variant, settings in variants.items():
            seeds = range(args.first_seed, args.first_seed + args.seeds)
            runs = [run(args.solver, settings, scenario, seed, args.budget) for seed in seeds]
            walls[variant] += sum(r[2] for r in runs)
            reached = [r[1] for r in runs if r[0]]
            totals[variant] += len(reached)
            mean = f"{np.mean(reached):.6g}" if reached else "-"
            cells += [f"{len(reached)}/{args.seeds}", mean]
        rows.append(f"| {sid} | " + " | ".join(cells) + " |")
        print(rows[-1], flush=True)
    print()
    print(header + " |")
    print("|---" * (1 + 2 * len(variants)) + "|")
    print("\n".join(rows))
    runs = args.seeds * len(scenarios)
    print("| total | " + " | ".join(f"{totals[v]}/{runs} | " for v in variants) + " |")
    for variant, wall in walls.items():
        print(f"{variant}: {wall:.1f} s wall for {runs} runs")
    if len(walls) == 2 and walls["old"] > 0:
        print(f"wall time new / old: {walls['new'] / walls['old']:.2f}")
    print(f"load after: {os.getloadavg()[0]:.2f} (1-min average)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
