"""MPC against the robust open-loop plans on the held-out plants of bench_robust.py
(docs/robustness.md, "Closed loop: mpc").

    PYTHONPATH=$PWD python benchmarks/bench_mpc.py [--draws 100] [--plants 0]
        [--estimation 0] [--identify 0] [--identify-noise 1] [--verify 0]
        [--verify-margin 0] [--track-state [--reforecast [--reforecast-once]]]
        [--verify-cost] [--goal-margin 0]
        [--guard [--guard-goal]] [--first-members 0]
        [--margin 0.015] [--hysteresis 0.02] [--initial SEQ] [--open-loop SEQ ...]
        [--replan-budget 48] [--first-budget 2000] [--threads 1] [--json PATH]
        [--tune-seed T [--oracle]] [--range R [--no-noise]] [--first-draw K]
    PYTHONPATH=$PWD python benchmarks/bench_mpc.py --combine A.json B.json ...

The draws are those of ``benchmarks/bench_robust.py``: its benchmark scenario (``paper``
on the physical plant, every mass, length, centre of mass and inertia within +-5 %, sensor
noise 1 mrad and 10 mrad/s) and its held-out plants (the first ``--draws`` of
``sample_models(scenario, 100, heldout=True)``). Every plan is evaluated with
:func:`ua_env.evaluate_robustness` on those draws: the open-loop ones (the paper plant's
certified optimum, the robust plans of bench_robust.py's table, MPC's first plan held open
loop, any ``--open-loop``) and MPC closed loop, as the policy
:class:`optimizers.solvers.mpc.batch.MPCBatchPolicy`, whose controllers see what the engine's
controller sees (the true state plus that step's noise draw) and replan on the nominal
model, or with ``--plants M`` on M training plants (``MPCSettings.plants``), or with
``--identify M`` on the arm an M-member filter identifies from the measured motion
(``MPCSettings.identify``; ``--verify S --verify-margin D``: a new rest must clear by D on
S of the filter's members, ``MPCSettings.verify``). ``--tune-seed T`` evaluates on
``--draws`` *training* draws of seed T instead of the held-out ones: for choosing
settings without looking at the held-out plants. ``--oracle`` (with ``--tune-seed``
only) is a diagnostic, not a controller: every draw's replanner predicts on that draw's
true arm (noise left out) from the first interval on, what perfect identification would
give it. ``--track-state``, ``--reforecast``, ``--reforecast-once``, ``--verify-cost``,
``--verify-delay``, ``--identify-delay``, ``--rescue-budget``, ``--lost-rescue``,
``--guard``, ``--guard-goal``, ``--first-members``, ``--goal-margin`` and ``--goal-band``:
``MPCSettings.track_state``, ``reforecast``, ``reforecast_once``, ``verify_cost``,
``verify_delay``, ``identify_delay``, ``rescue_budget``, ``lost_rescue``, ``guard``,
``guard_goal``, ``first_members``, ``goal_margin`` and ``goal_band``.

``--range R``: every mass, length, centre of mass and inertia range of the scenario's
``[uncertainty]`` set to R (the sensor noise kept, or none with ``--no-noise``), MPC's
prior included, and the draws the first ``--draws`` (up to 1000) of the evaluation seed
(:data:`ua_env.rollouts.robustness.EVALUATION_SEED`, :func:`ua_env.evaluate_robustness`'s
default: no solver or controller trains on it), or with ``--tune-seed`` of that seed.
``--first-draw K``: the draws K .. K + ``--draws`` - 1 instead of the first ones (every
draw is the same arm whatever K: fresh draws beside ones a setting was chosen on).

Printed: one markdown row per plan, success (reached the goal with no failure) and
completion (no failure), each with its 95 % Wilson interval, the mean E of the rollouts
that reached the goal with a 95 % normal interval, CVaR-90 of the penalised score and the
5 % quantile of the clearance; then MPC's E minus the best open-loop plan's (the robust
plan with the lowest mean E among those with success >= 97 %), paired draw by draw over the
draws both completed, with a 95 % normal interval; and the median and 90th percentile of
MPC's replanning time per interval (wall time: it depends on the machine and its load;
numba runs on ``--threads``), and the kernel work of a replanning, the mean number of
row-intervals it runs (one candidate over one interval on one model is one; the
identification filter's M members add M), which does not depend on the load. Last, one
line per draw on which MPC did not reach the goal: the draw's index, its outcome, the
step it ended on, its least clearance and final error, the true arm's three largest
parameter errors and the intervals it played whose rest MPC changed from its first plan.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time

import numba
import numpy as np
from bench_robust import HELDOUT_PLANTS, OPTIMUM, benchmark_scenario

import ua_env
from optimizers.cli.args import thread_count
from optimizers.solvers.mpc.batch import MPCBatchPolicy
from optimizers.solvers.mpc.estimation import GROUPS, arm_parameters
from optimizers.solvers.mpc.solver import MPCPolicy, MPCSettings
from ua_env.physics.model_batch import take_rows
from ua_env.physics.outcome import Outcome
from ua_env.rollouts.robustness import EVALUATION_SEED, wilson_interval
from ua_env.rollouts.sampling import draw_plants

#: The robust open-loop plans of docs/robustness.md ("Benchmark: plans on 100 held-out
#: plants"), found by bench_robust.py on training plants: receding, then ga.
ROBUST_PLANS = ("22221202211112112112", "21222120221211211210")
#: The robust receding plan found with the goal rule (docs/robustness.md, "The robustness
#: sweep"), the best open-loop plan of the sweep.
GOAL_RULE_PLAN = "21222120202112200201"
Z95 = 1.959963984540054


def mean_interval(values) -> tuple[float, float]:
    """Mean and the half-width of its 95 % normal interval (nan for fewer than 2 values)."""
    values = np.asarray(values, dtype=np.float64)
    if values.size < 2:
        return (float(values.mean()) if values.size else math.nan, math.nan)
    return float(values.mean()), float(Z95 * values.std(ddof=1) / math.sqrt(values.size))


def row(label: str, report: ua_env.RobustnessReport) -> str:
    low, high = report.success_interval
    c_low, c_high = wilson_interval(report.completions, report.n_models)
    energy, half = mean_interval(report.energy[report.reached_goal])
    clearance = report.to_dict()["min_clearance_quantiles"]["q05"]
    return (
        f"| {label} | {report.successes}/{report.n_models} ({low:.1%} .. {high:.1%}) | "
        f"{report.completions}/{report.n_models} ({c_low:.1%} .. {c_high:.1%}) | "
        f"{energy:.5g} +- {half:.2g} | {report.score_cvar:.4g} | {1e3 * clearance:+.1f} |"
    )


def widened(scenario, spread: float, *, noise: bool = True):
    """``scenario`` with every parameter range of its ``[uncertainty]`` set to ``spread``
    (and no sensor noise unless ``noise``); its name kept."""
    quiet = {} if noise else {"q_noise": 0.0, "qd_noise": 0.0}
    uncertainty = dataclasses.replace(scenario.uncertainty, masses=spread, lengths=spread,
                                      com=spread, inertias=spread, **quiet)  # fmt: skip
    return dataclasses.replace(scenario, uncertainty=uncertainty)


def parameter_names(n: int) -> list[str]:
    """The names of :func:`arm_parameters`' 4n entries: ``masses[0]`` .. ``inertias[n-1]``."""
    return [f"{group}[{j}]" for group in GROUPS for j in range(n)]


def failure_lines(scenario, report, draws, controllers, first: int) -> list[str]:
    """One line per draw of ``report`` (a closed loop) that did not reach the goal: index
    (``first`` + row), outcome, end step, least clearance, final error, the true arm's three
    largest relative parameter errors (``draws``: its :class:`PlantDraw` list) and the
    intervals before the end whose rest its controller changed from its first plan (the
    rests it applied; later changes were planned, never played)."""
    nominal = arm_parameters(scenario.arm)
    names = parameter_names(len(scenario.arm.masses))
    lines = []
    for b in np.flatnonzero(~report.reached_goal):
        error = arm_parameters(draws[b].plant.arm) / nominal - 1.0
        worst = ", ".join(f"{names[i]} {error[i]:+.1%}" for i in np.argsort(-abs(error))[:3])
        controller = controllers[int(b)]
        played = -(-int(report.steps[b]) // scenario.steps_per_interval)
        changed = np.flatnonzero(np.asarray(controller.plan)[:played]
                                 != controller.first_plan[:played])  # fmt: skip
        lines.append(
            f"draw {first + b}: {Outcome(int(report.outcome[b])).name.lower()} at step "
            f"{int(report.steps[b])}, clearance {1e3 * report.min_clearance[b]:+.1f} mm, "
            f"final error {report.final_error[b]:.3f} rad; arm {worst}; applied rests changed "
            f"at intervals {changed.tolist()} of the {played} played"
        )
    return lines


class OracleBatchPolicy(MPCBatchPolicy):
    """``--oracle``: MPC whose controller of draw b replans on true arm b (read from the
    plants: a bound on what identification can buy, not a controller)."""

    def __init__(self, scenario, policy, *, initial, plants):
        super().__init__(scenario, policy, initial=initial)
        self.plants = plants

    def __call__(self, observations, measured, interval: int, rows=None) -> np.ndarray:
        if interval == 0:  # the controllers are made at interval 0: give them their arms
            self.policy.reset(self.scenario, initial=self.initial)
            rows = np.arange(len(measured)) if rows is None else np.asarray(rows)
            self.controllers = {int(r): self.policy.fork() for r in rows}
            for r, controller in self.controllers.items():
                controller.identified = take_rows(self.plants, [r])
            return np.array([c(x, 0) for c, x in zip(self.controllers.values(), measured,
                                                      strict=True)], dtype=np.int64)  # fmt: skip
        return super().__call__(observations, measured, interval, rows)


def combine(paths: list[str]) -> None:
    """``--combine``: the figures of several ``--json`` runs (disjoint draws, e.g. one
    ``--first-draw`` each, run side by side) pooled per plan: reached the goal and
    completed with their 95 % Wilson intervals over all draws, the failures by outcome,
    and for mpc the median and 90th percentile of every replanning."""
    runs = []
    for path in paths:
        with open(path, encoding="utf-8") as handle:
            runs.append(json.load(handle))
    print(f"pooled over {len(paths)} runs: {', '.join(paths)}")
    print("| plan | reached the goal (95 % CI) | completed (95 % CI) | failures |")
    print("| --- | ---: | ---: | --- |")
    for label in runs[0]:
        figures = [run[label] for run in runs if label in run]
        if len(figures) != len(runs):
            continue  # a plan not in every run (its mpc first plan may differ)
        n = sum(f["n_models"] for f in figures)
        cells = []
        for key in ("successes", "completions"):
            k = sum(f[key] for f in figures)
            low, high = wilson_interval(k, n)
            cells.append(f"{k}/{n} ({low:.1%} .. {high:.1%})")
        failures = {o: sum(f["outcomes"][o] for f in figures) for o in figures[0]["outcomes"]}
        failures = ", ".join(f"{o} {c}" for o, c in failures.items() if c and o != "completed")
        print(f"| {label} | {cells[0]} | {cells[1]} | {failures or 'none'} |")
        if "replan_ms" in figures[0]:
            times = np.concatenate([f["replan_ms"] for f in figures])
            print(f"  replanning: median {np.median(times):.1f} ms, 90th percentile "
                  f"{np.percentile(times, 90):.1f} ms over {times.size}")  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--draws", type=int, default=HELDOUT_PLANTS, help="held-out draws")
    parser.add_argument("--plants", type=int, default=0, help="M training plants (0: nominal)")
    parser.add_argument("--plants-seed", type=int, default=0)
    parser.add_argument("--estimation", type=float, default=0.0, help="MPCSettings.estimation")
    parser.add_argument(
        "--identify",
        type=int,
        default=0,
        help="ensemble members identifying the arm (MPCSettings.identify)",
    )
    parser.add_argument("--identify-noise", type=float, default=1.0)
    parser.add_argument("--verify", type=int, default=0, help="MPCSettings.verify")
    parser.add_argument("--verify-margin", type=float, default=0.0, help="[m]")
    parser.add_argument("--verify-delay", type=float, default=0.0,
                        help="MPCSettings.verify_delay [s]")
    parser.add_argument("--identify-delay", type=float, default=0.0,
                        help="MPCSettings.identify_delay [s]")
    parser.add_argument("--rescue-budget", type=int, default=0,
                        help="MPCSettings.rescue_budget")
    parser.add_argument("--lost-rescue", action="store_true", help="MPCSettings.lost_rescue")
    parser.add_argument("--track-state", action="store_true", help="MPCSettings.track_state")
    parser.add_argument("--verify-cost", action="store_true", help="MPCSettings.verify_cost")
    parser.add_argument("--guard", action="store_true", help="MPCSettings.guard")
    parser.add_argument("--guard-goal", action="store_true", help="MPCSettings.guard_goal")
    parser.add_argument("--reforecast", action="store_true", help="MPCSettings.reforecast")
    parser.add_argument("--reforecast-once", action="store_true",
                        help="MPCSettings.reforecast_once")
    parser.add_argument("--goal-margin", type=float, default=0.0,
                        help="MPCSettings.goal_margin [rad]")
    parser.add_argument("--goal-band", type=float, default=0.0,
                        help="MPCSettings.goal_band [rad]")
    parser.add_argument("--first-members", type=int, default=0,
                        help="MPCSettings.first_members")
    parser.add_argument("--range", type=float, help="every parameter range of the prior "
                        "and the draws (default: the benchmark's 0.05)")
    parser.add_argument("--no-noise", action="store_true", help="with --range: no sensor noise")
    parser.add_argument("--tune-seed", type=int, help="training draws of this seed instead")
    parser.add_argument("--first-draw", type=int, default=0, metavar="K",
                        help="the draws K .. K + --draws - 1 (default 0)")  # fmt: skip
    parser.add_argument("--oracle", action="store_true", help="replan on the true arms")
    parser.add_argument("--margin", type=float, default=0.015, help="clearance margin [m]")
    parser.add_argument("--hysteresis", type=float, default=0.02)
    parser.add_argument("--replan-budget", type=int, default=48)
    parser.add_argument("--first-budget", type=int, default=2_000)
    parser.add_argument(
        "--initial", default=ROBUST_PLANS[0], help="first plan's warm start ('': best constant)"
    )
    parser.add_argument("--open-loop", action="append", default=[], metavar="SEQ")
    parser.add_argument("--threads", type=thread_count, default=1)
    parser.add_argument("--json", help="write the figures to this file")
    parser.add_argument("--combine", nargs="+", metavar="JSON",
                        help="only print the rows of these --json files' draws pooled")
    args = parser.parse_args(argv)
    if args.combine:
        combine(args.combine)
        return
    if args.oracle and (args.tune_seed is None or args.identify):
        parser.error("--oracle needs --tune-seed (never the held-out draws) and no --identify")
    most = HELDOUT_PLANTS if args.range is None and args.tune_seed is None else 1000
    if not 2 <= args.draws <= most:
        parser.error(f"--draws must be in 2 .. {most}")
    if not 0 <= args.first_draw <= most - args.draws:
        parser.error(f"--first-draw must be in 0 .. {most - args.draws} (the draws end by {most})")
    if args.no_noise and args.range is None:
        parser.error("--no-noise needs --range")
    try:
        settings = MPCSettings(
            replan_budget=args.replan_budget, rescue_budget=args.rescue_budget,
            lost_rescue=args.lost_rescue,
            identify_delay=args.identify_delay, first_budget=args.first_budget,
            margin=args.margin, hysteresis=args.hysteresis, plants=args.plants,
            plants_seed=args.plants_seed, estimation=args.estimation,
            identify=args.identify, identify_noise=args.identify_noise,
            verify=args.verify, verify_margin=args.verify_margin,
            verify_delay=args.verify_delay, track_state=args.track_state,
            verify_cost=args.verify_cost, guard=args.guard,
            guard_goal=args.guard_goal, reforecast=args.reforecast,
            reforecast_once=args.reforecast_once, first_members=args.first_members,
            goal_margin=args.goal_margin, goal_band=args.goal_band,
        )  # fmt: skip
    except (TypeError, ValueError) as error:
        parser.error(str(error))
    numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))

    scenario = benchmark_scenario()
    if args.range is not None:
        scenario = widened(scenario, args.range, noise=not args.no_noise)
    seed = args.tune_seed
    if seed is not None and (seed == args.plants_seed or seed < 0):
        parser.error("--tune-seed must be >= 0 and differ from --plants-seed (the controller's "
                     "draws)")  # fmt: skip
    if seed is None and args.range is not None:
        seed = EVALUATION_SEED
    # Draw i is the same arm whatever the count (its own seed sequence): take the last ones.
    end = args.first_draw + args.draws
    rows = np.arange(args.first_draw, end)
    heldout = take_rows(ua_env.sample_models(scenario, end, seed, heldout=seed is None), rows)
    plant_draws = draw_plants(scenario, end, seed, heldout=seed is None)[args.first_draw :]
    initial = [int(c) for c in args.initial] or None
    policy = MPCPolicy(settings)
    began = time.perf_counter()
    policy.reset(scenario, initial=initial)
    first_seconds = time.perf_counter() - began
    first = "".join(map(str, policy.first_plan))

    def evaluate(plan):
        return ua_env.evaluate_robustness(
            scenario, plan, models=heldout, heldout=args.tune_seed is None and args.range is None
        )

    plans = {f"paper-plant optimum {OPTIMUM}": OPTIMUM}
    plans.update({f"robust plan {s}": s for s in ROBUST_PLANS})
    plans[f"robust plan, goal rule {GOAL_RULE_PLAN}"] = GOAL_RULE_PLAN
    plans.update({f"--open-loop {s}": s for s in args.open_loop})
    plans[f"mpc first plan {first}, open loop"] = first
    reports = {label: evaluate([int(c) for c in s]) for label, s in plans.items()}
    if args.oracle:
        quiet = dataclasses.replace(scenario.uncertainty, q_noise=0.0, qd_noise=0.0)
        arms = take_rows(ua_env.sample_models(scenario, end, args.tune_seed, uncertainty=quiet),
                         rows)  # fmt: skip
        batch_policy = OracleBatchPolicy(scenario, policy, initial=initial, plants=arms)
    else:
        batch_policy = MPCBatchPolicy(scenario, policy, initial=initial)
    began = time.perf_counter()
    closed = evaluate(batch_policy)
    closed_seconds = time.perf_counter() - began
    times = np.asarray(batch_policy.replan_seconds)
    work = sum(c.interval_rows for c in batch_policy.controllers.values()) / len(times)
    mpc_label = (
        f"mpc closed loop, M = {args.plants}, estimation {args.estimation:g}, identify "
        f"{'the true arms (oracle)' if args.oracle else args.identify} (noise "
        f"{args.identify_noise:g}, verify {args.verify} at "
        f"{1e3 * args.verify_margin:g} mm{', cost' if args.verify_cost else ''}"
        f"{f', late by {1e3 * args.verify_delay:g} ms' if args.verify_delay else ''}"
        f"{f', delays to {1e3 * args.identify_delay:g} ms told' if args.identify_delay else ''}"
        f"{f', rescue {args.rescue_budget}' if args.rescue_budget else ''}"
        f"{' (also where lost)' if args.lost_rescue else ''}"
        f"{', state tracked' if args.track_state else ''}"
        f"{', reforecast' if args.reforecast else ''}"
        f"{' once' if args.reforecast_once else ''}"
        f"{', guard' if args.guard else ''}{' (goal)' if args.guard_goal else ''}"
        f"{f', first plan on {args.first_members} members' if args.first_members else ''}), margin "
        f"{1e3 * args.margin:g} mm, hysteresis {args.hysteresis:g}"
        f"{f', goal margin {args.goal_margin:g} rad' if args.goal_margin else ''}"
        f"{f', goal band {args.goal_band:g} rad' if args.goal_band else ''}"
    )

    # The best open-loop plan: of the robust ones (success >= 97 %), the lowest mean E.
    robust = {k: r for k, r in reports.items() if r.success_rate >= 0.97 and "paper" not in k}
    best = min(robust, key=lambda k: robust[k].energy_mean) if robust else None
    draws = "held-out" if args.tune_seed is None else f"training (seed {args.tune_seed})"
    if args.range is not None:
        draws += (f" (seed {EVALUATION_SEED})" if args.tune_seed is None else "") + (
            f", +-{args.range:g} on every parameter, "
            + ("no sensor noise" if args.no_noise else "the benchmark's sensor noise"))
    if args.first_draw:
        draws += f", draws {args.first_draw} .. {end - 1}"
    print(
        f"{args.draws} {draws} draws of bench_robust.py's scenario; {numba.get_num_threads()} "
        f"numba thread(s); replan budget {args.replan_budget}, first budget "
        f"{args.first_budget}, warm start {args.initial or 'best constant'}"
    )
    print("| plan | reached the goal (95 % CI) | completed (95 % CI) | E mean (reached) | "
          "CVaR-90 score | clearance 5 % [mm] |")  # fmt: skip
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    for label, report in {**reports, mpc_label: closed}.items():
        print(row(label, report))
    figures = {label: report.to_dict() for label, report in reports.items()}
    figures[mpc_label] = {
        **closed.to_dict(),
        "replan_ms_median": float(np.median(times) * 1e3),
        "replan_ms_p90": float(np.percentile(times, 90) * 1e3),
        "replan_ms": (times * 1e3).round(3).tolist(),  # every replanning, for --combine
        "replan_row_intervals_mean": float(work),
        "first_plan_seconds": first_seconds,
        "closed_loop_seconds": closed_seconds,
        "settings": vars(args),
    }
    if best is not None:
        both = (closed.outcome == 0) & (reports[best].outcome == 0)
        diff, half = mean_interval(closed.energy[both] - reports[best].energy[both])
        figures[mpc_label]["paired_E_difference_vs_best"] = [best, diff, half]
        print(
            f"mpc E minus the best open-loop plan's ({best}), paired over the "
            f"{int(both.sum())} draws both completed: {diff:+.4g} +- {half:.2g} "
            f"({diff / reports[best].energy_mean:+.3%})"
        )
    print(
        f"mpc replanning per interval: median {np.median(times) * 1e3:.1f} ms, 90th "
        f"percentile {np.percentile(times, 90) * 1e3:.1f} ms; first plan {first_seconds:.1f} s; "
        f"kernel work {work:.0f} row-intervals per replanning"
    )
    for line in failure_lines(scenario, closed, plant_draws, batch_policy.controllers,
                              args.first_draw):  # fmt: skip
        print(line)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(figures, handle, indent=2)


if __name__ == "__main__":
    main()
