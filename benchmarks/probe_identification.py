"""What MPC's identification learns of the arm, and what it cannot (docs/robustness.md,
"Identifying the arm").

    PYTHONPATH=$PWD python benchmarks/probe_identification.py [--draws 20] [--seed 7]
        [--members 64] [--intervals 3]

On ``--draws`` *training* draws of ``--seed`` of bench_robust.py's scenario (never the
held-out ones), the robust ``receding`` plan is played for ``--intervals`` intervals on the
true arm, each interval's end state measured with the scenario's sensor noise (Gaussian,
from a generator of the seed) and taken in by an :class:`optimizers.solvers.mpc.estimation.
ArmEnsemble` of ``--members`` members. Then the rest of the plan is predicted from the
last measured state on four arms: the identified one, the true one, and the two mixtures
(the identified dynamics with the true lengths, the true dynamics with the identified
lengths). Printed: the mean and largest absolute error of each one's predicted final
angles and minimum clearance against the true arm's prediction; the arm whose errors
are small knows what matters.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
from bench_mpc import ROBUST_PLANS
from bench_robust import benchmark_scenario

import ua_env
from optimizers.solvers.mpc.estimation import ArmEnsemble
from optimizers.solvers.mpc.prediction import predict_rests
from ua_env.physics.model_batch import take_rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--draws", type=int, default=20)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--members", type=int, default=64)
    parser.add_argument("--intervals", type=int, default=3)
    args = parser.parse_args(argv)
    scenario = benchmark_scenario()
    if not 1 <= args.intervals < scenario.n_intervals:
        parser.error(f"--intervals must be in 1 .. {scenario.n_intervals - 1}")
    if args.draws < 1 or args.members < 2:
        parser.error("--draws must be >= 1 and --members >= 2")
    u = scenario.uncertainty
    quiet = dataclasses.replace(u, q_noise=0.0, qd_noise=0.0)
    truths = ua_env.sample_models(scenario, args.draws, args.seed, uncertainty=quiet)
    ensemble = ArmEnsemble(scenario, args.members, seed=args.seed + 1)  # other draws
    plan = np.array([int(c) for c in ROBUST_PLANS[0]])
    n, j = scenario.n_joints, args.intervals
    sigma = np.concatenate([np.full(n, u.q_noise), np.full(n, u.qd_noise)])
    rng = np.random.default_rng(args.seed)
    errors: dict[str, list[tuple[float, float]]] = {}
    for b in range(args.draws):
        truth = take_rows(truths, [b])
        ensemble.reset()
        state = np.asarray(scenario.start, dtype=np.float64)
        measured = state + sigma * rng.standard_normal(2 * n)
        for interval in range(j):
            step = ua_env.advance_states(truth, state[None, :], interval, plan[interval])
            state = step.state[0]
            new = state + sigma * rng.standard_normal(2 * n)
            ensemble.update(measured, interval, plan[interval], new)
            measured = new
        identified = ensemble.mean_model()
        mixed_lengths = take_rows(identified, [0])
        mixed_lengths.plant_lengths[:] = truth.plant_lengths
        mixed_dynamics = take_rows(truth, [0])
        mixed_dynamics.plant_lengths[:] = identified.plant_lengths
        arms = {
            "identified arm": identified,
            "identified dynamics, true lengths": mixed_lengths,
            "true dynamics, identified lengths": mixed_dynamics,
            "nominal arm": None,
        }
        rest = plan[None, j:]
        reference = predict_rests(scenario, measured, j, rest, models=truth)
        reference_q = _final_angles(scenario, measured, j, rest, truth)
        for label, model in arms.items():
            pred = predict_rests(scenario, measured, j, rest, models=model)
            q = _final_angles(scenario, measured, j, rest, model)
            errors.setdefault(label, []).append(
                (
                    float(np.abs(q - reference_q).max()),
                    float(abs(pred.min_clearance[0] - reference.min_clearance[0])),
                )
            )
    print(
        f"{args.draws} training draws (seed {args.seed}), {args.members} members, "
        f"{j} measured intervals; errors against the true arm's prediction of the rest"
    )
    print("| arm predicting the rest | final angles, mean / max [mrad] | "
          "clearance, mean / max [mm] |")  # fmt: skip
    print("| --- | ---: | ---: |")
    for label, rows in errors.items():
        e = np.asarray(rows)
        print(
            f"| {label} | {1e3 * e[:, 0].mean():.1f} / {1e3 * e[:, 0].max():.1f} | "
            f"{1e3 * e[:, 1].mean():.1f} / {1e3 * e[:, 1].max():.1f} |"
        )


def _final_angles(scenario, state, interval, rest, model) -> np.ndarray:
    """The angles at the horizon of ``rest`` from ``state`` on ``model`` (nan if it fails)."""
    x = np.asarray(state, dtype=np.float64)[None, :]
    for column, k in enumerate(range(interval, scenario.n_intervals)):
        step = ua_env.advance_states(scenario if model is None else model, x, k,
                                     rest[:, column])  # fmt: skip
        if not step.completed[0]:
            return np.full(scenario.n_joints, np.nan)
        x = step.state
    return x[0, : scenario.n_joints]


if __name__ == "__main__":
    main()
