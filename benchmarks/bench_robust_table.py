"""An independent probe's table of the paper optimum under model error, re-measured by ua-env.

    PYTHONPATH=$PWD python benchmarks/bench_robust_table.py [--draws 200] [--json PATH]

The paper scenario's certified optimum ``22212022101020120121`` (E = 6.68033e6) executed on:

* the paper's model (the virtual force on every joint, the passive one included);
* the physical plant, whose motors deliver the actuated rows of the controller's model
  (the active share of the virtual force included; docs/robustness.md). The probe's
  other row, motors that deliver only the PSC law's torques without that share, is not a
  plant ua-env offers; it is printed as such;
* the paper's model with every mass, length, centre of mass and inertia off by up to +-1 %
  and +-5 % (uniform, :func:`optimizers.solvers.paper_draws.sample_paper_models`), and the
  physical plant at the same levels (:func:`ua_env.sample_models`), then at +-5 % with the
  benchmark's measurement noise (1 mrad, 10 mrad/s): the first ``--draws`` held-out draws
  of the scenario, the same arms at every level (common random numbers).

The nominal rows give the clearance and final angles of the motion continued through the
obstacle to the horizon (``bench_plant.py``); the sampled rows the share of draws that
collide and that complete, each with its 95 % Wilson interval. Prints a markdown table.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

import ua_env
from optimizers.solvers.paper_draws import sample_paper_models
from ua_env.physics.outcome import Outcome
from ua_env.rollouts.robustness import wilson_interval

sys.path.insert(0, str(Path(__file__).parent))
from bench_plant import OPTIMUM, continued  # noqa: E402

NOISE = {"q_noise": 1e-3, "qd_noise": 1e-2}


def _parameters(level: float) -> dict[str, float]:
    return {"masses": level, "lengths": level, "com": level, "inertias": level}


def _share(count: int, n: int) -> str:
    low, high = wilson_interval(count, n)
    return f"{count}/{n} = {count / n:.0%} ({low:.0%} .. {high:.0%})"


def nominal_row(label: str, scenario, sequence) -> dict:
    run = ua_env.simulate(scenario, sequence)
    states, clearances = continued(scenario, sequence, True)
    final = tuple(round(float(v), 3) for v in states[-1, : scenario.n_joints])
    return {"execution": label, "outcome": run.outcome.label,
            "min_clearance_mm": float(clearances.min() * 1e3), "final_q": final}  # fmt: skip


def sampled_row(label: str, scenario, sequence, models) -> dict:
    report = ua_env.evaluate_robustness(scenario, sequence, models=models)
    n = report.n_models
    collided = int(np.sum(report.outcome == Outcome.COLLISION))
    return {"execution": label, "draws": n, "collisions": collided,
            "collision_interval": wilson_interval(collided, n), "successes": report.successes,
            "success_interval": report.success_interval}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--draws", type=int, default=200, help="held-out draws per row")
    parser.add_argument("--json", default=None, help="also write the rows here")
    args = parser.parse_args(argv)
    if not 1 <= args.draws <= 1000:
        parser.error(f"--draws must lie in 1 .. 1000 (the held-out set), got {args.draws}")
    sequence = [int(c) for c in OPTIMUM]
    paper = ua_env.load_scenario("paper")
    physical = dataclasses.replace(paper, plant="physical")
    rows = [
        nominal_row("the paper's model (virtual force on every joint)", paper, sequence),
        nominal_row("physical plant: motors also deliver the active share of the virtual "
                    "force", physical, sequence),  # fmt: skip
    ]
    for level in (0.01, 0.05):
        models = sample_paper_models(paper, args.draws, heldout=True,
                                     uncertainty=_parameters(level))  # fmt: skip
        rows.append(sampled_row(f"the paper's model, parameters +-{level:.0%}", paper,
                                sequence, models))  # fmt: skip
    for level, noise in ((0.01, {}), (0.05, {}), (0.05, NOISE)):
        table = {**_parameters(level), **noise}
        models = ua_env.sample_models(physical, args.draws, heldout=True, uncertainty=table)
        extra = ", noise 1 mrad, 10 mrad/s" if noise else ""
        rows.append(sampled_row(f"physical plant, parameters +-{level:.0%}{extra}", physical,
                                sequence, models))  # fmt: skip
    print(f"sequence {OPTIMUM} on the paper scenario; sampled rows: the first {args.draws} "
          "held-out draws")  # fmt: skip
    print("| executed on | min clearance [mm] | final q [rad] | collide (95 % CI) | "
          "complete (95 % CI) |")  # fmt: skip
    print("| --- | ---: | --- | ---: | ---: |")
    for row in rows:
        if "draws" in row:
            print(f"| {row['execution']} | | | {_share(row['collisions'], row['draws'])} | "
                  f"{_share(row['successes'], row['draws'])} |")  # fmt: skip
        else:
            q = ", ".join(f"{v:.3f}" for v in row["final_q"])
            print(f"| {row['execution']} ({row['outcome']}) | {row['min_clearance_mm']:+.2f} | "
                  f"({q}) | | |")  # fmt: skip
    print("| physical plant: motors deliver only the PSC law's torques | not a plant ua-env "
          "offers (docs/robustness.md) | | | |")  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
