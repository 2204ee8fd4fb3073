"""The torque env's default task, written once: ``UnderactuatedAvoidTorque-v0``'s scenario.

The paper scenario on the physical plant, each motor limited to the largest torque that the
robust PSC plan ``22221202211112112112`` (docs/robustness.md) makes it deliver there,
rounded to 1 mN m: the limits of the optimal-control reference of docs/trajopt.md
(``optimizers.trajopt.plan_limited_scenario`` computes them from the plan), so a torque
policy and that reference solve the same problem.
"""

from __future__ import annotations

import dataclasses

from ua_env.scenarios.scenario import Scenario, load_scenario

__all__ = ["TORQUE_LIMITS", "TORQUE_TASK_SCENARIO", "torque_task_scenario"]

#: The base scenario of the task (a built-in name).
TORQUE_TASK_SCENARIO = "paper"
#: The motors' limits [N m], one per actuated joint.
TORQUE_LIMITS = (1.288, 0.421)


def torque_task_scenario() -> Scenario:
    """The paper scenario on the physical plant with the motor limits :data:`TORQUE_LIMITS`."""
    scenario = load_scenario(TORQUE_TASK_SCENARIO).with_plant("physical")
    limits = dataclasses.replace(scenario.limits, torque=TORQUE_LIMITS)
    return dataclasses.replace(scenario, limits=limits)
