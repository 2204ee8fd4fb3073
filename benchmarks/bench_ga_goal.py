"""Does a solver reach the goal? Its defaults against a baseline's settings, at one budget.

For every scenario, every seed: one run of ``--solver`` (default ``ga``) at its defaults
with ``--settings`` applied (``new``) and one at its baseline settings (``old``: for the GA
the paper's, :data:`optimizers.solvers.ga.PAPER_SETTINGS`, the defaults before the memetic
settings; for every other solver its defaults as they are), both at ``--budget`` evaluations
(the board's 5 000), in this process. Prints, per scenario, how many runs of each reached
the goal (final max_i |q_i - q_d,i| within the scenario's ``goal_tolerance``, no failure),
the mean E of the runs that reached it, the load (``uptime``) and the ratio of the two
variants' wall times.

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

from bench_goal_reach import add_scenario_arguments, chosen_scenarios, compare

from optimizers.solvers.ga import PAPER_SETTINGS
from optimizers.solvers.registry import get_solver

#: The ``old`` variant's settings of a solver: its defaults (no override), but for the GA.
BASELINES = {"ga": PAPER_SETTINGS}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--solver", default="ga", help="a registered solver (default ga)")
    add_scenario_arguments(parser)
    parser.add_argument("--seeds", type=int, default=5, help="how many seeds")
    parser.add_argument("--first-seed", type=int, default=0, help="the first seed")
    parser.add_argument("--budget", type=int, default=5_000)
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
    scenarios = chosen_scenarios(parser, args)
    variants = {"old": dict(BASELINES.get(args.solver, {})), "new": overrides}
    if args.only:
        variants = {args.only: variants[args.only]}
    print(f"load before: {os.getloadavg()[0]:.2f} (1-min average); budget {args.budget}, "
          f"seeds {args.first_seed}-{args.first_seed + args.seeds - 1}, {args.solver}: "
          f"new = defaults + {overrides}, old = defaults + {variants.get('old', {})}")  # fmt: skip
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    walls = compare(args.solver, variants, scenarios, seeds, args.budget)
    if len(walls) == 2 and walls["old"] > 0:
        print(f"wall time new / old: {walls['new'] / walls['old']:.2f}")
    print(f"load after: {os.getloadavg()[0]:.2f} (1-min average)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
