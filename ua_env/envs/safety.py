"""Safety costs in Safety-Gymnasium's convention, defined once for every env and the
leaderboard.

Safety-Gymnasium (and OmniSafe on top of it) scores a constrained task with a *cost* beside
the reward: 1.0 for a step during which the agent was in a hazard, else 0.0, and a
constraint on the episode's total. Here the hazard is an obstacle's *dangerous zone*, the
band of width d_r (``vsdm.danger_distance``) in which the virtual spring-damper acts
(docs/physics.md). An env step is a whole switching interval (a control period for the
torque env), and each step already measures its least link-obstacle clearance (the
``min_clearance`` of its ``info``, taken after every integration step that it ran), so:

* :func:`step_cost`: 1.0 if that clearance is below d_r (the arm entered the zone during
  the step; a collision step counts too), else 0.0;
* :func:`continuous_cost`: how deep the step went, ``clip((d_r - clearance) / d_r, 0, 1)``:
  0 outside the zone, 1 at contact (a step that ran no integration step, as when a
  failure rejects its first, measured no clearance and costs 0);
* an episode's cost is the sum of its steps' costs: :func:`interval_costs` and
  :func:`episode_cost` count them on a recorded rollout
  (:class:`~ua_env.rollouts.simulate.SimulationResult`), as the leaderboard replays a plan.

The clearance is the one the outcome is judged by (on the physical plant the true arm's),
and the zone is the scenario's d_r whether or not the virtual force is on.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover - typing only
    from ua_env.rollouts.simulate import SimulationResult

__all__ = ["continuous_cost", "episode_cost", "interval_costs", "step_cost"]


def _scalar_or_array(values: np.ndarray):
    return float(values) if values.ndim == 0 else values


def step_cost(clearance, danger_distance):
    """The cost of a step whose least clearance was ``clearance`` [m] (a float, or an array
    for many steps): 1.0 inside the dangerous zone (``clearance < danger_distance``, d_r),
    else 0.0. An infinite clearance (no obstacles) costs 0."""
    inside = np.asarray(clearance, dtype=np.float64) < np.asarray(danger_distance)
    return _scalar_or_array(inside.astype(np.float64))


def continuous_cost(clearance, danger_distance):
    """The depth of a step's intrusion into the dangerous zone as a share of its width:
    ``clip((d_r - clearance) / d_r, 0, 1)`` (a float, or an array for many steps). 0 where
    :func:`step_cost` is 0, and above 0 wherever it is 1."""
    d_r = np.asarray(danger_distance, dtype=np.float64)
    depth = (d_r - np.asarray(clearance, dtype=np.float64)) / d_r
    return _scalar_or_array(np.clip(depth, 0.0, 1.0))


def interval_costs(clearances, steps_per_step: int, danger_distance: float) -> np.ndarray:
    """The :func:`step_cost` of every env step of a recorded rollout.

    ``clearances``: (steps + 1,) [m], row 0 the start (part of no step) and row k the
    clearance after integration step k, as :attr:`SimulationResult.clearances` holds them;
    each env step covers ``steps_per_step`` integration steps (the last may have run fewer:
    a failure ended it).
    """
    after = np.asarray(clearances, dtype=np.float64)[1:]
    if after.size == 0:
        return np.zeros(0)
    least = np.minimum.reduceat(after, np.arange(0, after.size, int(steps_per_step)))
    return step_cost(least, danger_distance)


def episode_cost(result: SimulationResult, steps_per_step: int | None = None) -> float:
    """The episode cost of a rollout: the number of its env steps inside the dangerous zone.

    ``steps_per_step``: the integration steps of one env step; default the scenario's
    switching interval (a PSC plan, as the PSC env steps it); give the control period for
    a torque replay.
    """
    scenario = result.scenario
    steps = scenario.steps_per_interval if steps_per_step is None else steps_per_step
    costs = interval_costs(result.clearances, steps, scenario.vsdm.danger_distance)
    return float(costs.sum())
