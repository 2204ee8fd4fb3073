"""MPC against open-loop plans on sampled true plants (docs/robustness.md, "Closed loop: mpc").

    PYTHONPATH=$PWD python benchmarks/bench_mpc.py [--plants 100] [--range 0.05]
        [--q-noise 1e-3] [--qd-noise 1e-2] [--margin 0.015] [--hysteresis 0.02] [--initial SEQ]
        [--open-loop SEQ ...]

The nominal scenario is ``paper`` on the physical plant. Each of ``--plants`` true arms has
every mass, length, centre of mass and inertia drawn uniformly within +-``--range`` of the
nominal (relative; a centre of mass is kept on its link), from the held-out seed
``--seed``; its controller's sensors carry Gaussian noise (``--q-noise`` rad,
``--qd-noise`` rad/s, drawn per RK4 step by the engine). Evaluated on the same draws:

* each open-loop plan: the certified optimum of the paper plant, MPC's own first plan
  (made with the margin, then held open loop) and any ``--open-loop`` sequence, all plants
  in one :func:`ua_env.simulate_batch` call;
* MPC closed loop (its first plan warm-started from ``--initial``, by default from the
  best constant sequence): per plant, interval by interval, the policy gets the true state plus
  Gaussian noise of the same standard deviations, replans on the nominal model, and the
  true plant runs the interval (:func:`ua_env.advance_states` on that plant's model).

Printed: success rate with its 95 % Wilson interval, the mean E of the successful runs and
of all runs with a 95 % normal interval, the CVaR-90 of E over all runs, the median
clearance, and for MPC the median and 90th percentile of the replanning time per
interval (wall time: it depends on the machine and its load; numba runs on ``--threads``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time

import numba
import numpy as np

import ua_env
from optimizers.mpc import MPCPolicy
from ua_env.physics.model import Disturbances, compile_model
from ua_env.physics.model_batch import stack_models

OPTIMUM = "22212022101020120121"  # certified optimum of "paper" (docs/solvers.md), E = 6.68033e6
HELD_OUT_SEED = 14_2026_12_16  # the draws of this benchmark; never used by a search


def sample_arms(arm, n: int, rng: np.random.Generator, spread: float) -> list:
    """``n`` true arms: every mass, length, centre of mass and inertia times U(1 +- spread)."""

    def scaled(values):
        values = np.asarray(values, dtype=np.float64)
        return values * rng.uniform(1 - spread, 1 + spread, size=values.shape)

    arms = []
    for _ in range(n):
        lengths = scaled(arm.lengths)
        com = np.minimum(scaled(arm.com), lengths)
        inertias = None if arm.inertias is None else tuple(scaled(arm.inertias).tolist())
        arms.append(
            dataclasses.replace(
                arm,
                masses=tuple(scaled(arm.masses).tolist()),
                lengths=tuple(lengths.tolist()),
                com=tuple(com.tolist()),
                inertias=inertias,
            )
        )
    return arms


def summary(completed, energy, clearance) -> dict:
    """Success rate (Wilson 95 %), E statistics, clearance median."""
    completed = np.asarray(completed, dtype=bool)
    energy = np.asarray(energy, dtype=np.float64)
    n, k = len(completed), int(completed.sum())
    z = 1.959964
    centre = (k + z * z / 2) / (n + z * z)
    half = z * math.sqrt(k * (n - k) / n + z * z / 4) / (n + z * z)
    ok = energy[completed]
    tail = np.sort(energy)[-max(1, int(math.ceil(0.1 * n))) :]
    return {
        "success": k / n,
        "success_ci": [centre - half, centre + half],
        "E_mean_success": float(ok.mean()) if k else math.nan,
        "E_mean_success_ci95": float(z * ok.std(ddof=1) / math.sqrt(k)) if k > 1 else math.nan,
        "E_mean_all": float(energy.mean()),
        "E_cvar90_all": float(tail.mean()),
        "clearance_median_mm": float(np.median(clearance) * 1e3),
    }


def closed_loop(policy, nominal, models, q_noise, qd_noise, seed, initial):
    """Play ``policy`` on every true plant; returns (completed, energy, clearance, times)."""
    n = nominal.n_joints
    sigma = np.concatenate([np.full(n, q_noise), np.full(n, qd_noise)])
    completed, energy, clearance, times = [], [], [], []
    for b, model in enumerate(models):
        rng = np.random.default_rng([seed, 1, b])
        plant = stack_models([model])
        policy.reset(nominal, initial=initial)
        state = np.asarray(nominal.start, dtype=np.float64)
        total, lowest, ok = 0.0, math.inf, True
        for j in range(nominal.n_intervals):
            psc = policy(state + sigma * rng.standard_normal(2 * n), j)
            step = ua_env.advance_states(plant, state[None, :], j, [psc])
            total += float(step.energy[0])
            lowest = min(lowest, float(step.min_clearance[0]))
            state = step.state[0]
            if not step.completed[0]:
                ok = False
                break
        completed.append(ok)
        energy.append(total)
        clearance.append(lowest)
        times.extend(policy.replan_seconds)
    return completed, energy, clearance, times


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--plants", type=int, default=100)
    parser.add_argument("--seed", type=int, default=HELD_OUT_SEED)
    parser.add_argument("--range", type=float, default=0.05, dest="spread")
    parser.add_argument("--q-noise", type=float, default=1e-3)
    parser.add_argument("--qd-noise", type=float, default=1e-2)
    parser.add_argument("--margin", type=float, default=0.015)
    parser.add_argument("--hysteresis", type=float, default=0.02)
    parser.add_argument("--replan-budget", type=int, default=48)
    parser.add_argument("--first-budget", type=int, default=2_000)
    parser.add_argument(
        "--initial", default="", help="warm start of MPC's first plan (default: the best constant)"
    )
    parser.add_argument("--open-loop", action="append", default=[], metavar="SEQ")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--json", help="write the figures to this file")
    args = parser.parse_args(argv)
    if args.plants < 2 or not 0 <= args.spread < 1:
        parser.error("--plants must be >= 2 and --range in [0, 1)")
    numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))

    nominal = dataclasses.replace(ua_env.load_scenario("paper"), plant="physical")
    rng = np.random.default_rng(args.seed)
    models = [
        compile_model(
            nominal,
            plant=dataclasses.replace(nominal, arm=arm),
            disturbances=Disturbances(q_noise=args.q_noise, qd_noise=args.qd_noise, seed=s),
        )
        for arm, s in zip(
            sample_arms(nominal.arm, args.plants, rng, args.spread),
            rng.integers(0, 2**62, size=args.plants).tolist(),
            strict=True,
        )
    ]
    policy = MPCPolicy(
        replan_budget=args.replan_budget,
        first_budget=args.first_budget,
        margin=args.margin,
        hysteresis=args.hysteresis,
    )
    began = time.perf_counter()
    initial = [int(c) for c in args.initial] or None
    policy.reset(nominal, initial=initial)
    first_seconds = time.perf_counter() - began
    first = "".join(map(str, policy.first_plan))
    plans = {"paper-plant optimum": OPTIMUM, "mpc first plan, open loop": first}
    plans.update({f"--open-loop {s}": s for s in args.open_loop})

    figures = {}
    batch = stack_models(models)
    for label, seq in plans.items():
        result = ua_env.simulate_batch(batch, np.array([[int(c) for c in seq]]))
        figures[label] = summary(result.completed, result.energy, result.min_clearance)
        figures[label]["sequence"] = seq
    completed, energy, clearance, times = closed_loop(
        policy, nominal, models, args.q_noise, args.qd_noise, args.seed, initial
    )
    figures["mpc closed loop"] = summary(completed, energy, clearance)
    figures["mpc closed loop"].update(
        replan_ms_median=float(np.median(times) * 1e3),
        replan_ms_p90=float(np.percentile(times, 90) * 1e3),
        first_plan_seconds=first_seconds,
    )

    print(
        f"{args.plants} plants (+-{args.spread:.0%}, seed {args.seed}), physical plant, "
        f"noise {args.q_noise} rad / {args.qd_noise} rad/s, margin {args.margin * 1e3:g} mm, "
        f"hysteresis {args.hysteresis}, replan budget {args.replan_budget}, "
        f"{numba.get_num_threads()} numba thread(s)"
    )
    print("| plan | success [95% CI] | mean E, successes | mean E, all | CVaR-90 E | "
          "median clearance [mm] |")  # fmt: skip
    print("| --- | --- | ---: | ---: | ---: | ---: |")
    for label, f in figures.items():
        lo, hi = f["success_ci"]
        print(
            f"| {label} | {f['success']:.0%} [{lo:.0%}, {hi:.0%}] | "
            f"{f['E_mean_success']:.6g} +- {f['E_mean_success_ci95']:.2g} | "
            f"{f['E_mean_all']:.6g} | {f['E_cvar90_all']:.5g} | "
            f"{f['clearance_median_mm']:.2f} |"
        )
    mpc = figures["mpc closed loop"]
    print(
        f"mpc replanning per interval: median {mpc['replan_ms_median']:.1f} ms, "
        f"90th percentile {mpc['replan_ms_p90']:.1f} ms; first plan {first_seconds:.1f} s; "
        f"first plan {first}"
    )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(figures, handle, indent=2)


if __name__ == "__main__":
    main()
