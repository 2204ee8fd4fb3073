"""Plans on 100 held-out true plants of the paper scenario (docs/robustness.md).

    PYTHONPATH=$PWD python benchmarks/bench_robust.py [--solver ga] [--models 16]
        [--statistic mean] [--margin 0.01] [--budget 3000] [--seed 0] [--plan SEQ ...]
        [--ppo-model runs/ppo-robust-paper-seed0/best_model.pt] [--plants 100]

The physical plant, every mass, length, centre of mass and inertia off by up to +-5 %
(uniform), measurement noise 1 mrad and 10 mrad/s; the scenario's held-out draws. It
evaluates the paper's certified optimum, any ``--plan`` given, and the plan a robust
``ga`` or ``receding`` run finds on its training draws (seeded, never the held-out ones),
and prints one markdown row per plan: how many reached the goal with no failure (the
success of docs/robustness.md) with its 95 % Wilson interval, how many completed (goal
reached or not), mean E of the rollouts that reached the goal (and its ratio to the paper
optimum's 6.68033e6), CVaR-90 of the penalised score, the 5 % quantile of the clearance and
the settings of the run.
``--ppo-model PATH`` also evaluates a saved PPO policy (``ua-train-ppo --env-id
UnderactuatedAvoidRobust-v0``) in closed loop on the same held-out plants. The setting
is :mod:`ua_env.scenarios.robust_benchmark`'s, the one that env id trains in.
``--json PATH`` also writes the reports.
"""

from __future__ import annotations

import argparse
import json
import time

import ua_env
from optimizers.solvers.ga import PAPER_SETTINGS
from optimizers.solvers.registry import get_solver
from ua_env.scenarios.robust_benchmark import BENCHMARK_UNCERTAINTY, benchmark_scenario

OPTIMUM = "22212022101020120121"  # certified optimum of "paper" (docs/solvers.md)
PAPER_OPTIMUM_ENERGY = 6.68033e6
UNCERTAINTY = BENCHMARK_UNCERTAINTY
HELDOUT_PLANTS = 100


def row(label: str, report: ua_env.RobustnessReport, how: str) -> str:
    low, high = report.success_interval
    energy = report.energy_mean
    ratio = "n/a" if energy is None else f"{energy / PAPER_OPTIMUM_ENERGY:.3f}"
    energy_text = "n/a" if energy is None else f"{energy:.4g}"
    clearance = report.to_dict()["min_clearance_quantiles"]["q05"]
    return (
        f"| {label} | {report.successes}/{report.n_models} ({low:.1%} .. {high:.1%}) | "
        f"{report.completions}/{report.n_models} | {energy_text} | {ratio} | "
        f"{report.score_cvar:.3g} | {1e3 * clearance:+.1f} | {how} |"
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--solver", default="ga", choices=["ga", "receding", "none"])
    parser.add_argument("--models", type=int, default=16, help="M training plants")
    parser.add_argument("--statistic", default="mean", choices=["mean", "cvar"])
    parser.add_argument("--alpha", type=float, default=0.9)
    parser.add_argument("--margin", type=float, default=0.01, help="clearance margin [m]")
    parser.add_argument("--budget", type=int, default=3000, help="evaluations (sequences)")
    parser.add_argument("--population", type=int, default=50, help="ga population")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--plan", nargs="*", default=[], help="more plans to evaluate")
    parser.add_argument("--plants", type=int, default=HELDOUT_PLANTS,
                        help="held-out plants to evaluate on (at most 1000)")
    parser.add_argument("--ppo-model", default=None, metavar="PATH",
                        help="also evaluate this saved PPO policy (closed loop)")
    parser.add_argument("--json", default=None, help="write the reports here")
    args = parser.parse_args(argv)

    scenario = benchmark_scenario()
    heldout = ua_env.sample_models(scenario, args.plants, heldout=True)
    plans = [("nominal optimum " + OPTIMUM, OPTIMUM, "paper-plant optimum")]
    plans += [(f"plan {p}", p, "given") for p in args.plan]
    if args.solver != "none":
        robust = {"models": args.models, "statistic": args.statistic, "alpha": args.alpha,
                  "clearance_margin": args.margin}  # fmt: skip
        settings = {}
        if args.solver == "ga":  # the paper's GA, as docs/robustness.md's figures ran it
            generations = max(1, args.budget // args.population)
            settings = PAPER_SETTINGS | {"population": args.population, "generations": generations}
        solver = get_solver(args.solver, **settings)
        start = time.perf_counter()
        result = solver.solve(scenario, budget=args.budget, seed=args.seed, robust=robust)
        seconds = time.perf_counter() - start
        sequence = "".join(str(int(c)) for c in result.sequence)
        how = (
            f"{args.solver}, M = {args.models}, {args.statistic}, margin "
            f"{1e3 * args.margin:g} mm, {result.evaluations} evaluations "
            f"({result.extra['robust']['rollouts']} rollouts), seed {args.seed}, {seconds:.0f} s"
        )
        plans.append((f"robust {args.solver} {sequence}", sequence, how))
    print("| plan | reached the goal (95 % CI) | completed | E mean (reached) | / 6.68033e6 | "
          "CVaR-90 score | clearance 5 % [mm] | how |")  # fmt: skip
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
    reports = {}
    for label, plan, how in plans:
        report = ua_env.evaluate_robustness(
            scenario, [int(c) for c in plan], models=heldout, heldout=True
        )
        reports[label] = {**report.to_dict(), "how": how, "plan": plan}
        print(row(label, report, how), flush=True)
    if args.ppo_model:
        from optimizers.solvers.ppo import load_policy

        policy = load_policy(args.ppo_model)
        report = ua_env.evaluate_robustness(
            scenario, policy.closed_loop(scenario), models=heldout, heldout=True
        )
        meta = policy.meta
        how = (f"{meta.get('env_id', '?')}, seed {meta.get('seed', '?')}, "
               f"{meta.get('num_timesteps', '?')} steps, closed loop")  # fmt: skip
        label = f"PPO {args.ppo_model}"
        reports[label] = {**report.to_dict(), "how": how, "plan": args.ppo_model}
        print(row(label, report, how), flush=True)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(reports, f, indent=2)


if __name__ == "__main__":
    main()
