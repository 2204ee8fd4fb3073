"""The documented limits of a scenario: how much work one rollout may be, and how large its
derived quantities may get (``docs/scenario_format.md``, "Limits").

Each limit is checked when a :class:`~ua_env.scenarios.definition.Scenario` is built, so a
scenario that would take hours per rollout, exhaust the memory or overflow to ``inf`` is
refused with an error naming the field, before any work starts:

* **steps**: N = horizon / time_step at most :data:`MAX_STEPS` (the paper: 1,000). A
  rollout's recorded trajectory is N + 1 states, and every rollout runs N RK4 steps;
* **controllers**: the C(n, n_active) PSCs at most :data:`MAX_CONTROLLERS` (the paper: 3),
  the env's action count and the batch of one tree-search level;
* **obstacles**: at most :data:`MAX_OBSTACLES`, each polygon at most
  :data:`MAX_POLYGON_VERTICES` vertices: every RK4 step measures every obstacle; a moving
  obstacle at most its own width from one RK4 step to the next (:func:`check_obstacle_speeds`:
  a faster one could pass through a link between two steps, unseen);
* **magnitudes**: every number at most :data:`~ua_env.scenarios.parts.MAX_MAGNITUDE` in size
  (checked by the parts themselves), and so the derived quantities: the arm's moment of
  inertia about its base when stretched out, and the largest score a rollout can get,
  ``(2 N + 2) C`` with C the per-step cost bound (:mod:`ua_env.physics.outcome`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ua_env.scenarios.parts import MAX_MAGNITUDE, Circle, Polygon, ScenarioError, Segment

if TYPE_CHECKING:  # pragma: no cover
    from ua_env.scenarios.definition import Scenario

__all__ = [
    "MAX_CONTROLLERS",
    "MAX_OBSTACLES",
    "MAX_POLYGON_VERTICES",
    "MAX_STEPS",
    "check_obstacle_count",
    "check_obstacle_speeds",
    "check_scenario_bounds",
    "check_step_count",
    "obstacle_width",
    "step_cost_bound",
]

#: The most RK4 steps per rollout, N = horizon / time_step (the paper: 1,000).
MAX_STEPS = 1_000_000
#: The most PSCs, C(n, n_active) (the paper: 3; a 14-link arm with 7 passive joints: 3,432).
MAX_CONTROLLERS = 10_000
#: The most obstacles in one scenario (the built-ins have at most 3).
MAX_OBSTACLES = 1_000
#: The most vertices of one polygon obstacle.
MAX_POLYGON_VERTICES = 1_000


def check_obstacle_count(count: int, source: str = "obstacles") -> None:
    """Refuse more than :data:`MAX_OBSTACLES` obstacles (called before they are built)."""
    if count > MAX_OBSTACLES:
        raise ScenarioError(
            f"{source} lists {count:,} obstacles; at most {MAX_OBSTACLES:,} are allowed"
        )


def check_step_count(horizon: float, time_step: float) -> None:
    """Refuse horizon / time_step above :data:`MAX_STEPS`, before anything rounds it (a
    time_step of 1e-310 makes the ratio ``inf``, which no integer holds)."""
    ratio = horizon / time_step
    if not ratio <= MAX_STEPS:
        # a count a reader can take in: whole with separators, or in 3 digits when huge
        shown = f"{round(ratio):,}" if ratio < 1e15 else f"{ratio:.3g}"
        raise ScenarioError(
            f"horizon / time_step = {shown} steps per rollout; at most {MAX_STEPS:,} are "
            "allowed: lengthen time_step or shorten horizon"
        )


def obstacle_width(obstacle, direction: tuple[float, float]) -> float:
    """The obstacle's extent [m] along ``direction`` (a non-zero vector): how far it moves
    along that line from first covering a point to leaving it."""
    if isinstance(obstacle, Circle):
        return 2.0 * obstacle.radius
    norm = math.hypot(*direction)
    ux, uy = direction[0] / norm, direction[1] / norm
    if isinstance(obstacle, Polygon):
        along = [x * ux + y * uy for x, y in obstacle.vertices]
        return max(along) - min(along)
    # a segment's capsule: the segment's extent and the radius on both sides
    return abs((obstacle.b[0] - obstacle.a[0]) * ux + (obstacle.b[1] - obstacle.a[1]) * uy) + (
        2.0 * obstacle.radius
    )


def _top_speed(motion) -> tuple[float, tuple[float, float]]:
    """The largest speed [m/s] of an obstacle's motion, and the line it moves along."""
    if motion.kind == "linear":
        return math.hypot(*motion.velocity), motion.velocity
    if motion.kind == "periodic":
        return 2.0 * math.pi * motion.frequency * math.hypot(*motion.amplitude), motion.amplitude
    return 0.0, (0.0, 0.0)


def check_obstacle_speeds(obstacles, time_step: float) -> None:
    """Refuse a moving obstacle that travels farther than its own extent along its motion
    in one RK4 step: the links are lines and collisions are judged at the steps, so such
    an obstacle could cross a link between two steps and never be seen to touch it.

    A bare segment (radius 0) is not checked: it has no thickness, so a link parallel to it
    could pass it unseen at any speed, and a link that is not parallel crosses it for as
    long as the two lines intersect, which is what the steps see."""
    for i, obstacle in enumerate(obstacles):
        speed, direction = _top_speed(obstacle.motion)
        if not speed > 0.0 or (isinstance(obstacle, Segment) and obstacle.radius == 0.0):
            continue
        travel, width = speed * time_step, obstacle_width(obstacle, direction)
        if not travel <= width:
            raise ScenarioError(
                f"obstacles[{i}] moves up to {travel:.3g} m in one time_step ({speed:.3g} m/s "
                f"x {time_step:g} s), more than its own size of {width:.3g} m along its motion: "
                "it could pass through a link between two steps unseen; slow it down, "
                "enlarge it or shorten time_step"
            )


def step_cost_bound(scenario: Scenario) -> float:
    """C = sum_i W_i max_angle_error^2 + sum_i W_{n+i} max_speed^2: the largest cost
    e^T W e of one step at a state that has not diverged (``inf`` if it overflows)."""
    n = scenario.n_joints
    limits = scenario.limits
    # x * x, not x ** 2: a float power raises OverflowError, a product gives inf.
    return math.fsum(scenario.weights[:n]) * (limits.max_angle_error * limits.max_angle_error) + (
        math.fsum(scenario.weights[n:]) * (limits.max_speed * limits.max_speed)
    )


def check_scenario_bounds(scenario: Scenario) -> None:
    """Raise :class:`ScenarioError` naming the field if ``scenario`` breaks a limit."""
    check_step_count(scenario.horizon, scenario.time_step)
    steps = round(scenario.horizon / scenario.time_step)
    arm = scenario.arm
    controllers = scenario.n_pscs
    if controllers > MAX_CONTROLLERS:
        raise ScenarioError(
            f"arm.passive: {arm.n_joints} joints with {len(arm.passive)} passive give "
            f"C({arm.n_joints}, {len(arm.active)}) = {controllers:,} PSCs; at most "
            f"{MAX_CONTROLLERS:,} are allowed"
        )
    check_obstacle_count(len(scenario.obstacles))
    for i, obstacle in enumerate(scenario.obstacles):
        if isinstance(obstacle, Polygon) and len(obstacle.vertices) > MAX_POLYGON_VERTICES:
            raise ScenarioError(
                f"obstacles[{i}] has {len(obstacle.vertices):,} vertices; at most "
                f"{MAX_POLYGON_VERTICES:,} are allowed"
            )
    check_obstacle_speeds(scenario.obstacles, scenario.time_step)
    # The moment of inertia of the stretched-out arm about its base bounds every entry of
    # the mass matrix M(q).
    inertia, reach = 0.0, 0.0
    for mass, length, com, own in zip(arm.masses, arm.lengths, arm.com, arm.inertias, strict=True):
        inertia += own + mass * (reach + com) * (reach + com)
        reach += length
    if not inertia <= MAX_MAGNITUDE:
        raise ScenarioError(
            f"arm.masses, arm.lengths and arm.inertias give the arm a moment of inertia of "
            f"{inertia:g} kg m^2 about its base; at most {MAX_MAGNITUDE:g} is allowed"
        )
    worst = (2 * steps + 2) * step_cost_bound(scenario)
    if not worst <= MAX_MAGNITUDE:
        raise ScenarioError(
            f"weights, limits.max_speed and limits.max_angle_error give a failed rollout a "
            f"score of up to {worst:g}; at most {MAX_MAGNITUDE:g} is allowed (see "
            "docs/outcomes.md, 'The score')"
        )
