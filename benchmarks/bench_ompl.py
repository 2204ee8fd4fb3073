"""OMPL's control planners against random search and the receding-horizon solver, at equal
budgets, and what one evaluation costs each of them.

For every scenario, solver and seed: the final score (E when the rollout completes; see
``docs/outcomes.md``), its outcome, the evaluations spent (for the OMPL planners K interval
propagations count as one, see ``optimizers.solvers.ompl_planners``), the evaluations after which
the run had found its final best, the wall time, and for the OMPL planners the planning
runs and how many of them reached the goal. Then, per solver, the median, best and worst
score over the seeds, the mean wall time, the cost of one evaluation (wall time /
evaluations over its seeds) with its ratio to one evaluation of ``random`` at the same
budget, measured in this run, and the RK4 steps one evaluation simulates with the cost
ratio per step. An OMPL evaluation is K whole propagations, about a whole rollout of steps
(a propagation that fails stops there); a random sequence's rollout stops at its first
failure, often early, so its steps per evaluation (the mean over 1 000 uniformly random
sequences, seed 0: what random search draws) can be a fraction of the horizon. With
several scenarios, a last table gives each planner's ratio per scenario; the machine's
load average is printed before and after each scenario.

    python benchmarks/bench_ompl.py [--scenario paper] [--budget 2000] [--seeds 3]
        [--solvers ompl-rrt,ompl-kpiece,ompl-est,random,receding] [--before [PATH]]
    python benchmarks/bench_ompl.py --suite ua-bench-v3 --scenario all --seeds 2 \
        --solvers ompl-rrt,ompl-kpiece,ompl-est,random

``--scenario`` takes one name or id, several comma-separated, or ``all`` (every scenario of
``--suite``). ``--before`` also runs each OMPL planner on an older propagation path, listed
as ``<name>:before``, so that one run gives the cost ratio before and after: ``uncached``
(the default) steps every propagation (``reuse=False``: before repeated propagations were
answered from memory, see ``optimizers.solvers.ompl_planners``), ``advance_states`` also
steps through the checked batch function on one row per call (``stepping =
"advance_states"``, before the lean :class:`ua_env.rollouts.stepper.IntervalStepper`). An
OMPL row's *steps/eval* counts the RK4 steps run, so reused propagations lower it. Every
solver runs with one numba thread, as in a leaderboard worker. Needs the ``planning``
extra (``ompl``).
"""

from __future__ import annotations

import argparse
import os
import time

import numba
import numpy as np

from optimizers import get_solver
from optimizers.benchmark.suite import load_suite
from ua_env import load_scenario, simulate_batch

DEFAULT_SOLVERS = "ompl-rrt,ompl-kpiece,ompl-est,random,receding"
#: The suffix of an OMPL planner run on an old propagation path (``--before``).
BEFORE = ":before"
#: ``--before``'s choices: the settings of the old path they name.
OLD_PATHS = {
    "uncached": {"reuse": False},
    "advance_states": {"reuse": False, "stepping": "advance_states"},
}


def best_after(history, score: float) -> int | None:
    """Evaluations after which the run's best first equalled its final ``score``."""
    return next((evals for evals, best in history if best <= score), None)


def make_solver(label: str, before: str = "uncached"):
    """The solver of a row label: ``name``, or ``name:before`` on the old OMPL path
    ``before`` (a key of :data:`OLD_PATHS`)."""
    if label.endswith(BEFORE):
        return get_solver(label.removesuffix(BEFORE), **OLD_PATHS[before])
    return get_solver(label)


def run(
    label: str, scenario, budget: int, seeds: int, before: str = "uncached"
) -> list[tuple[float, float, int, int]]:
    """(score, wall seconds, evaluations, RK4 steps or -1 if unknown) of each seed's run,
    printed as they finish."""
    rows = []
    make_solver(label, before).solve(scenario, budget=2, seed=0)  # code loaded: not timed
    for seed in range(seeds):
        start = time.perf_counter()
        result = make_solver(label, before).solve(scenario, budget=budget, seed=seed)
        seconds = time.perf_counter() - start
        runs = ""
        if "runs" in result.extra and "exact_runs" in result.extra:
            runs = f"  planning runs {result.extra['runs']} ({result.extra['exact_runs']} exact)"
        if "reused" in result.extra:
            runs += f", {result.extra['reused']} of {result.extra['propagations']} reused"
        print(
            f"  {label:19s} seed {seed}  score {result.score:.6g} ({result.outcome.label})  "
            f"evaluations {result.evaluations}, best after "
            f"{best_after(result.history, result.score)}  {seconds:.1f} s{runs}",
            flush=True,
        )
        rows.append((result.score, seconds, result.evaluations, result.extra.get("steps", -1)))
    return rows


def random_steps(scenario, n: int = 1_000) -> float:
    """Mean RK4 steps of the rollouts of ``n`` uniformly random sequences (seed 0): what one
    evaluation of random search simulates."""
    scenario = load_scenario(scenario)
    p = scenario.n_pscs
    draws = np.random.default_rng(0).integers(0, p, size=(n, scenario.n_intervals))
    return float(np.mean(simulate_batch(scenario, draws).steps))


def load_average() -> str:
    try:
        return " ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:  # pragma: no cover - not on every platform
        return "unknown"


def bench_scenario(
    where: str, scenario, names: list[str], budget: int, seeds: int, before: str = "uncached"
) -> dict:
    """Run every solver of ``names`` on one scenario and print its table; returns each
    solver's cost of one evaluation divided by random's."""
    print(f"load average (1, 5, 15 min) at the start: {load_average()}")
    print(f"{where}, budget {budget} evaluations, seeds 0-{seeds - 1}:")
    summary = {name: run(name, scenario, budget, seeds, before) for name in names}
    cost = {
        name: sum(row[1] for row in rows) / sum(row[2] for row in rows)
        for name, rows in summary.items()
    }
    steps = {
        name: sum(row[3] for row in rows) / sum(row[2] for row in rows)
        for name, rows in summary.items()
        if all(row[3] >= 0 for row in rows)
    }
    steps["random"] = random_steps(scenario)
    print(
        f"\n  {'solver':19s} {'median score':>14s} {'best':>14s} {'worst':>14s} {'wall s':>8s}"
        f" {'us/eval':>9s} {'x random':>9s} {'steps/eval':>11s} {'x per step':>11s}"
    )
    for name, rows in summary.items():
        scores = np.array([row[0] for row in rows])
        seconds = np.mean([row[1] for row in rows])
        ratio = cost[name] / cost["random"]
        per_step = f"{'-':>11s} {'-':>11s}"
        if name in steps:
            per_step = f"{steps[name]:11.0f} {ratio * steps['random'] / steps[name]:11.1f}"
        print(
            f"  {name:19s} {np.median(scores):14.1f} {scores.min():14.1f} "
            f"{scores.max():14.1f} {seconds:8.1f} {cost[name] * 1e6:9.0f} {ratio:9.1f} {per_step}"
        )
    print(
        f"\n  cost of one evaluation / one evaluation of random (same budget, this run); "
        f"random's steps/eval: mean over 1 000 uniformly random sequences; "
        f"load average at the end: {load_average()}\n",
        flush=True,
    )
    return {name: cost[name] / cost["random"] for name in names}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--scenario",
        default="paper",
        help="a scenario, an id of --suite, several comma-separated, or all (of --suite)",
    )
    parser.add_argument("--suite", default=None, help="take --scenario from this suite")
    parser.add_argument("--budget", type=int, default=2_000, help="evaluations per run")
    parser.add_argument("--seeds", type=int, default=3, help="seeds 0 .. N-1 (default 3)")
    parser.add_argument("--solvers", default=DEFAULT_SOLVERS, help="comma-separated names")
    parser.add_argument(
        "--before",
        nargs="?",
        const="uncached",
        default=None,
        choices=sorted(OLD_PATHS),
        help="also run the OMPL planners on an old propagation path (default: uncached)",
    )
    args = parser.parse_args(argv)
    if args.budget < 2 or args.seeds < 1:
        parser.error("--budget must be at least 2 and --seeds at least 1")
    if args.scenario == "all" and args.suite is None:
        parser.error("--scenario all needs --suite")
    names = [name for name in args.solvers.split(",") if name]
    if "random" not in names:
        names.append("random")  # the reference of the cost ratio
    if args.before:
        names += [name + BEFORE for name in names if name.startswith("ompl-")]
    numba.set_num_threads(1)  # as in a leaderboard worker
    suite = None if args.suite is None else load_suite(args.suite)
    ids = suite.ids() if args.scenario == "all" else args.scenario.split(",")
    ratios = {}
    for scenario_id in ids:
        scenario = scenario_id if suite is None else suite[scenario_id].scenario
        where = scenario_id if suite is None else f"{args.suite} {scenario_id}"
        ratios[scenario_id] = bench_scenario(
            where, scenario, names, args.budget, args.seeds, args.before or "uncached"
        )
    if len(ids) > 1:
        planners = [name for name in names if name != "random"]
        print("cost of one evaluation / one of random, per scenario:")
        print(f"  {'scenario':24s}" + "".join(f" {name:>19s}" for name in planners))
        for scenario_id, row in ratios.items():
            print(f"  {scenario_id:24s}" + "".join(f" {row[name]:19.1f}" for name in planners))
        spans = ", ".join(
            f"{name} {min(r[name] for r in ratios.values()):.1f}-"
            f"{max(r[name] for r in ratios.values()):.1f}x"
            for name in planners
        )
        print(f"  range: {spans}")


if __name__ == "__main__":
    main()
