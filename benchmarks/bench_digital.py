"""One plan under the digital controller: measurement delay and motor response.

    PYTHONPATH=$PWD python benchmarks/bench_digital.py [--sequence 22221202211112112112]
        [--delays 0 0.01 0.02 0.04] [--response 0.5]

Plays the plan with ``simulate`` on the paper scenario's physical plant (nominal arm, no
noise): first as today's continuous controller, then with sample-and-hold at k = 1 and no
delay, then at the given torque response for each delay. Prints a Markdown table: the
outcome, whether the goal is reached, the final angle error, the minimum clearance and the
energy E of eq. (21). See docs/robustness.md, "The digital controller".
"""

from __future__ import annotations

import argparse
import dataclasses

import ua_env
from ua_env.scenarios.plant import Disturbances

ROBUST_RECEDING = "22221202211112112112"  # the robust receding plan of docs/robustness.md


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sequence", default=ROBUST_RECEDING)
    parser.add_argument("--delays", type=float, nargs="+", default=[0.0, 0.01, 0.02, 0.04])
    parser.add_argument("--response", type=float, default=0.5)
    args = parser.parse_args()
    plan = [int(c) for c in args.sequence]
    nominal = dataclasses.replace(ua_env.load_scenario("paper"), plant="physical")
    rows = [("continuous (today)", Disturbances()),
            ("sample-and-hold, k = 1, no delay", Disturbances(sample_hold=True))]  # fmt: skip
    for delay in args.delays:
        rows.append((f"k = {args.response:g}, delay {delay * 1e3:g} ms",
                     Disturbances(sample_hold=True, delay=delay, torque_response=args.response)))
    print("| controller | outcome | goal reached | final error [rad] | min clearance [mm] | E |")
    print("| --- | --- | --- | --- | --- | --- |")
    for label, disturbances in rows:
        r = ua_env.simulate(dataclasses.replace(nominal, disturbances=disturbances), plan)
        print(f"| {label} | {r.outcome.label} | {'yes' if r.reached_goal else 'no'} | "
              f"{r.max_angle_error:.3f} | {r.min_clearance * 1e3:.1f} | {r.energy:.6g} |")


if __name__ == "__main__":
    main()
