"""Does a solver reach the goal? Candidate settings of any solver side by side, at one budget.

For every scenario, every seed and every variant (a JSON object of constructor arguments,
``{}`` for the solver's defaults): one run of ``--solver`` at ``--budget`` evaluations (the
board's 5 000), in this process, one numba thread. Prints, per scenario, how many runs of
each variant reached the goal (final max_i |q_i - q_d,i| within the scenario's
``goal_tolerance``, no failure) and the mean E of those runs, then the totals, each
variant's wall time and the load (``uptime``'s 1-minute average) before and after.

    python benchmarks/bench_goal_reach.py --solver annealing --first-seed 100 --seeds 5 \\
        --variants '{"restarts": 0}' '{"restarts": 2}'         # validation seeds
    python benchmarks/bench_goal_reach.py --solver mcts --set outside --seeds 1 \\
        --variants '{"restarts": 0}' '{}'                     # scenarios outside the suite
    python benchmarks/bench_goal_reach.py --solver ga --variants '{}' '{"failed_prefixes": true}'

A variant's keys are constructor arguments; ``failed_prefixes`` is one of every search
solver (``ga``, ``annealing``, ``mcts``, ``nevergrad``, ``receding``), and for a solver
without it the attribute of that name that every solver has is set.

Candidate defaults are compared on validation data only: seeds from 100 up
(``--first-seed``) or ``--set outside``, never the board's seeds 0-4 on its scenarios. The
scenario sets (shared with ``bench_ga_goal.py``, which compares a solver's defaults with
its baseline through :func:`compare`): ``--set board``, ``ua-bench-v3``; ``--set outside``,
validation layouts of ``UnderactuatedAvoidRandom-v0`` with a goal-reaching plan and the
v1 / v2 scenarios whose best-known plan reaches the goal.
``--out FILE`` also writes one JSON line per run (scenario, seed, variant, reached, E,
final error, wall time), to recount without rerunning.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numba
import numpy as np

from optimizers.benchmark.layout_feasibility import load_feasibility
from optimizers.benchmark.suite import load_suite
from optimizers.solvers.registry import available_solvers, get_solver, takes_setting
from ua_env import simulate
from ua_env.io.checks import check_bool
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


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """``--set``, ``--scenarios`` and ``--layouts``: which scenarios :func:`chosen_scenarios`
    gives."""
    parser.add_argument("--set", choices=("board", "outside"), default="board")
    parser.add_argument("--scenarios", help="comma-separated ids (of --set board)")
    parser.add_argument("--layouts", type=int, default=10, help="validation layouts (outside)")


def chosen_scenarios(parser: argparse.ArgumentParser, args) -> list[tuple[str, object]]:
    """The scenarios ``args`` name (an unknown id is the parser's error, exit 2)."""
    if args.set == "outside":
        return outside_scenarios(args.layouts)
    ids = args.scenarios.split(",") if args.scenarios else None
    try:
        return board_scenarios(ids)
    except KeyError as exc:
        parser.error(f"--scenarios: {exc.args[0]}")


def make_solver(name: str, settings: dict):
    """The solver ``name`` with ``settings``, its constructor arguments; ``failed_prefixes``
    (failed prefixes answered from memory, docs/solvers.md) for a solver whose constructor
    lacks it sets the :class:`~optimizers.solvers.base.Solver` attribute of that name."""
    if "failed_prefixes" in settings and not takes_setting(name, "failed_prefixes"):
        settings = dict(settings)
        failed = check_bool("failed_prefixes", settings.pop("failed_prefixes"), error=ValueError)
        solver = get_solver(name, **settings)
        solver.failed_prefixes = failed
        return solver
    return get_solver(name, **settings)


def run(solver: str, settings: dict, scenario, seed: int, budget: int) -> dict:
    """One solve: whether it reached the goal, its E, final error and wall time."""
    start = time.perf_counter()
    result = make_solver(solver, settings).solve(scenario, seed=seed, budget=budget)
    return {
        "reached": bool(result.rollout.reached_goal),
        "energy": float(result.energy),
        "error": float(result.rollout.max_angle_error),
        "wall": time.perf_counter() - start,
    }


def compare(solver: str, variants: dict[str, dict], scenarios, seeds: range, budget: int,
            out=None) -> dict[str, float]:
    """Every variant (label -> settings) of ``solver`` on every scenario and seed: a row per
    scenario as it runs (each variant's reached count and mean E reached), then the table,
    the totals and each variant's wall time, which it returns. With ``out`` (a text file),
    one JSON line per run too."""
    walls, totals, rows = dict.fromkeys(variants, 0.0), dict.fromkeys(variants, 0), []
    for sid, scenario in scenarios:
        cells = []
        for label, settings in variants.items():
            runs = [run(solver, settings, scenario, seed, budget) for seed in seeds]
            for seed, r in zip(seeds, runs, strict=True):
                if out is not None:
                    line = {"scenario": sid, "seed": seed, "variant": settings, **r}
                    out.write(json.dumps(line) + "\n")
                    out.flush()
            walls[label] += sum(r["wall"] for r in runs)
            reached = [r["energy"] for r in runs if r["reached"]]
            totals[label] += len(reached)
            mean = f"{np.mean(reached):.6g}" if reached else "-"
            cells += [f"{len(reached)}/{len(seeds)}", mean]
        rows.append(f"| {sid} | " + " | ".join(cells) + " |")
        print(rows[-1], flush=True)
    print()
    print("| scenario | " + " | ".join(f"{v}: reached | {v}: mean E reached" for v in variants)
          + " |")  # fmt: skip
    print("|---" * (1 + 2 * len(variants)) + "|")
    print("\n".join(rows))
    runs = len(seeds) * len(scenarios)
    print("| total | " + " | ".join(f"{t}/{runs} | " for t in totals.values()) + " |")
    for label, wall in walls.items():
        print(f"{label}: {wall:.1f} s wall for {runs} runs")
    return walls


def parse_variants(parser: argparse.ArgumentParser, solver: str, texts: list[str]) -> list:
    """The ``--variants`` as dicts, each checked by building the solver with it."""
    variants = []
    for text in texts:
        try:
            settings = json.loads(text)
            if not isinstance(settings, dict):
                raise ValueError(f"a JSON object of settings, got {text!r}")
            make_solver(solver, settings)
        except (ValueError, TypeError) as exc:
            parser.error(f"--variants {text}: {exc}")
        variants.append(settings)
    return variants


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--solver", required=True, help="a registered solver, e.g. annealing")
    parser.add_argument("--variants", nargs="+", default=["{}"], help="JSON settings, one each")
    add_scenario_arguments(parser)
    parser.add_argument("--seeds", type=int, default=5, help="how many seeds")
    parser.add_argument("--first-seed", type=int, default=100, help="the first seed")
    parser.add_argument("--budget", type=int, default=5_000)
    parser.add_argument("--out", help="also write one JSON line per run to this file")
    args = parser.parse_args(argv)
    if args.solver not in available_solvers():
        parser.error(f"--solver: unknown solver {args.solver!r}")
    if args.seeds < 1 or args.first_seed < 0 or args.budget < 1:
        parser.error("--seeds and --budget must be >= 1, --first-seed >= 0")
    variants = parse_variants(parser, args.solver, args.variants)
    scenarios = chosen_scenarios(parser, args)
    numba.set_num_threads(1)
    out = open(args.out, "a") if args.out else None  # noqa: SIM115 (closed below)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    labels = [json.dumps(v, sort_keys=True) for v in variants]
    print(f"load before: {os.getloadavg()[0]:.2f} (1-min average); {args.solver}, budget "
          f"{args.budget}, seeds {seeds.start}-{seeds.stop - 1}, set {args.set}",
          flush=True)  # fmt: skip
    compare(args.solver, dict(zip(labels, variants, strict=True)), scenarios, seeds,
            args.budget, out=out)  # fmt: skip
    if out is not None:
        out.close()
    print(f"load after: {os.getloadavg()[0]:.2f} (1-min average)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
