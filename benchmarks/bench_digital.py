"""One plan under the digital controller: measurement delay and motor response.

    PYTHONPATH=$PWD python benchmarks/bench_digital.py [--sequence 22221202211112112112]
        [--delays 0 0.01 0.02 0.04] [--response 0.5] [--mpc]

Plays the plan with ``simulate`` on the paper scenario's physical plant (nominal arm, no
noise): first as today's continuous controller, then with sample-and-hold at k = 1 and no
delay, then at the given torque response for each delay. Prints a Markdown table: the
outcome, whether the goal is reached, the final angle error, the minimum clearance and the
energy E of eq. (21). With ``--mpc`` each delayed row is followed by ``mpc``'s closed loop
on the same plant (first plan warm-started from the plan, 200 candidates, 24 per
replanning, seed 0; the controller's memory carried interval by interval) and the median
replanning time. See docs/robustness.md, "The digital controller".
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

import ua_env
from ua_env.scenarios.plant import Disturbances

ROBUST_RECEDING = "22221202211112112112"  # the robust receding plan of docs/robustness.md


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sequence", default=ROBUST_RECEDING)
    parser.add_argument("--delays", type=float, nargs="+", default=[0.0, 0.01, 0.02, 0.04])
    parser.add_argument("--response", type=float, default=0.5)
    parser.add_argument("--mpc", action="store_true", help="also run mpc's closed loop")
    args = parser.parse_args()
    plan = [int(c) for c in args.sequence]
    nominal = dataclasses.replace(ua_env.load_scenario("paper"), plant="physical")
    rows = [("continuous (today)", Disturbances()),
            ("sample-and-hold, k = 1, no delay", Disturbances(sample_hold=True))]  # fmt: skip
    for delay in args.delays:
        rows.append((f"k = {args.response:g}, delay {delay * 1e3:g} ms",
                     Disturbances(sample_hold=True, delay=delay, torque_response=args.response)))
    extra = " replanning median [ms] |" if args.mpc else ""
    print(f"| controller | outcome | goal reached | final error [rad] | min clearance [mm] | E |"
          f"{extra}")
    print("| --- | --- | --- | --- | --- | --- |" + (" --- |" if args.mpc else ""))
    for i, (label, disturbances) in enumerate(rows):
        scenario = dataclasses.replace(nominal, disturbances=disturbances)
        r = ua_env.simulate(scenario, plan)
        print(f"| {label} | {_cells(r)} |" + (" |" if args.mpc else ""), flush=True)
        if args.mpc and i >= 2:
            closed, seconds = _mpc_run(scenario, plan)
            print(f"| {label}, mpc | {_cells(closed)} | {1e3 * np.median(seconds):.0f} |",
                  flush=True)


def _cells(r) -> str:
    return (f"{r.outcome.label} | {'yes' if r.reached_goal else 'no'} | "
            f"{r.max_angle_error:.3f} | {r.min_clearance * 1e3:.1f} | {r.energy:.6g}")


def _mpc_run(scenario, plan):
    """mpc's closed loop on ``scenario`` (the true plant is the nominal one): the rollout
    of the sequence it applied, and its replanning times [s]."""
    from optimizers.solvers.mpc.solver import MPCPolicy

    policy = MPCPolicy(first_budget=200, replan_budget=24, seed=0)
    policy.reset(scenario, initial=plan)
    state, memory = np.asarray(scenario.start, dtype=np.float64), None
    for j in range(scenario.n_intervals):
        step = ua_env.advance_states(scenario, state[None, :], j, policy(state, j),
                                     memory=memory)  # fmt: skip
        if not step.completed[0]:
            break
        state, memory = step.state[0], step.memory
    return ua_env.simulate(scenario, policy.plan), policy.replan_seconds


if __name__ == "__main__":
    main()
