"""The paper scenario's certified optimum on the paper plant and on the physical plant.

    PYTHONPATH=$PWD python benchmarks/bench_plant.py [--sequence 22212022101020120121]

For each execution it prints what the engine reports (outcome, the step it ended at, the
clearance it saw up to then, the energy) and, because a rollout ends at its first contact,
the same motion continued through the obstacle to the horizon (the deepest penetration and
the final angles a rollout that ignored the collision would reach; it is what an
independent model that does not stop at contact reports). The continued run steps the same
compiled RK4 step as the engine and is checked to equal it up to the engine's last step.
See docs/robustness.md.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

import ua_env
from ua_env.physics.integrator import clearance_at, rk4_step
from ua_env.physics.model import compile_model, make_workspace

OPTIMUM = "22212022101020120121"  # certified optimum of "paper" (docs/solvers.md), E = 6.68033e6


def continued(scenario, sequence, virtual_force):
    """States and clearances of the whole horizon, collisions ignored."""
    model = compile_model(scenario)
    ws = make_workspace(model)
    x = np.asarray(scenario.start, dtype=np.float64).copy()
    states = [x.copy()]
    clearances = [clearance_at(model, ws, 0.0, x)]
    torque = np.zeros(0)
    for k in range(model.n_steps):
        psc = sequence[k // model.steps_per_interval]
        if not rk4_step(model, ws, k * model.time_step, x, psc, virtual_force, torque):
            break  # an inadmissible PSC: the continued run ends too
        x = ws.next_state.copy()
        states.append(x)
        clearances.append(clearance_at(model, ws, (k + 1) * model.time_step, x))
    return np.array(states), np.array(clearances)


def measure(label, scenario, sequence, virtual_force):
    run = ua_env.simulate(scenario, sequence, virtual_force=virtual_force)
    states, clearances = continued(scenario, sequence, virtual_force)
    # The continued run is the engine's own run up to where the engine stopped.
    np.testing.assert_array_equal(states[: run.steps + 1], run.states)
    n = scenario.n_joints
    final = ", ".join(f"{v:.3f}" for v in states[-1, :n])
    print(
        f"{label:<44} {run.outcome.label:>9} {run.steps:>5} {run.min_clearance * 1e3:>+9.2f} "
        f"{run.energy:>11.6g} {clearances.min() * 1e3:>+10.2f}  ({final})"
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sequence", default=OPTIMUM, help="PSC indices, one per interval")
    args = parser.parse_args(argv)
    sequence = [int(c) for c in args.sequence]
    paper = ua_env.load_scenario("paper")
    physical = dataclasses.replace(paper, plant="physical")
    print(f"sequence {args.sequence} on the paper scenario")
    print(
        f"{'execution':<44} {'outcome':>9} {'steps':>5} {'clear/mm':>9} {'energy E':>11} "
        f"{'cont./mm':>10}  final q (continued) [rad]"
    )
    measure("paper plant (Q_v on every joint)", paper, sequence, True)
    measure("physical plant (motors carry Q_v,A)", physical, sequence, True)
    measure("paper plant, no virtual force", paper, sequence, False)
    measure("physical plant, no virtual force", physical, sequence, False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
