"""Scenarios: the complete, immutable description of one planning problem.

A :class:`Scenario` says everything a rollout needs and nothing else: the arm and which of
its joints are passive, the obstacles and how they move, the virtual spring-damper
constants, the controller gains, the start and goal states, the time grid and the cost
weights. Scenarios are plain data: frozen dataclasses that round-trip through TOML files
(:func:`load_scenario`, :func:`save_scenario`). Variants are made with
:func:`dataclasses.replace`, never by mutation.

Conventions (used everywhere in ua-env):

* Lengths in metres, masses in kilograms, angles in radians, times in seconds.
* Joint indices are 0-based: joint 0 is at the base, link ``i`` runs from joint ``i`` to
  joint ``i + 1``. The paper's "joint 3 is passive" is ``passive = [2]`` here.
* A state is ``x = (q_0 .. q_{n-1}, qdot_0 .. qdot_{n-1})`` with *relative* joint angles.

The built-in scenarios live as TOML files in ``ua_env/scenarios/``; ``load_scenario("paper")``
reads ``paper.toml``. See ``docs/scenario_format.md`` for the file format.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

import tomli_w

__all__ = [
    "Arm",
    "Circle",
    "Controller",
    "Limits",
    "Motion",
    "Obstacle",
    "Polygon",
    "Scenario",
    "ScenarioError",
    "Segment",
    "VirtualSpringDamper",
    "builtin_scenarios",
    "load_scenario",
    "save_scenario",
]


class ScenarioError(ValueError):
    """A scenario (or scenario file) is malformed or unphysical. The message names the field."""


# --------------------------------------------------------------------------------------
# Small validation helpers. They raise ScenarioError naming the offending field.
# --------------------------------------------------------------------------------------


def _floats(name: str, values: Any, length: int | None = None) -> tuple[float, ...]:
    if isinstance(values, (str, bytes)) or not isinstance(values, Sequence | tuple | list):
        try:
            values = list(values)
        except TypeError:
            raise ScenarioError(f"{name} must be a list of numbers, got {values!r}") from None
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int | float):
            try:
                v = float(v)  # numpy scalars
            except (TypeError, ValueError):
                raise ScenarioError(f"{name} must hold numbers, got {v!r}") from None
        v = float(v)
        if not math.isfinite(v):
            raise ScenarioError(f"{name} must be finite, got {v!r}")
        out.append(v)
    if length is not None and len(out) != length:
        raise ScenarioError(f"{name} must have {length} entries, got {len(out)}")
    return tuple(out)


def _sequence(name: str, values: Any) -> tuple:
    """``values`` as a tuple; a scalar or a string is an error naming the field."""
    if isinstance(values, str | bytes):
        raise ScenarioError(f"{name} must be a list, got {values!r}")
    try:
        return tuple(values)
    except TypeError:
        raise ScenarioError(f"{name} must be a list, got {values!r}") from None


def _point(name: str, value: Any) -> tuple[float, float]:
    x, y = _floats(name, value, 2)
    return (x, y)


def _positive(name: str, value: Any, *, allow_zero: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ScenarioError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = "non-negative" if allow_zero else "positive"
        raise ScenarioError(f"{name} must be {bound} and finite, got {value!r}")
    return v


def _check_keys(section: str, data: Mapping[str, Any], allowed: Sequence[str]) -> None:
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise ScenarioError(
            f"unknown key(s) {unknown} in {section}; allowed keys are {sorted(allowed)}"
        )


# --------------------------------------------------------------------------------------
# The arm
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Arm:
    """A planar serial chain of revolute joints moving in a horizontal plane (no gravity).

    Attributes:
        masses: link masses m_i [kg], all positive.
        lengths: link lengths l_i [m], all positive.
        com: distance r_i of link i's centre of mass from its proximal joint [m], in [0, l_i].
        inertias: moment of inertia I_i of link i about its centre of mass [kg m^2]. ``None``
            (the default) means a uniform rod, I_i = m_i l_i^2 / 12; the paper gives none.
        passive: 0-based indices of the passive (unactuated) joints; at least one, not all.
    """

    masses: tuple[float, ...]
    lengths: tuple[float, ...]
    com: tuple[float, ...]
    passive: tuple[int, ...]
    inertias: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        masses = _floats("arm.masses", self.masses)
        n = len(masses)
        if n < 2:
            raise ScenarioError(f"arm must have at least 2 links, got {n}")
        lengths = _floats("arm.lengths", self.lengths, n)
        com = _floats("arm.com", self.com, n)
        for i in range(n):
            _positive(f"arm.masses[{i}]", masses[i])
            _positive(f"arm.lengths[{i}]", lengths[i])
            if not 0.0 <= com[i] <= lengths[i]:
                raise ScenarioError(
                    f"arm.com[{i}] = {com[i]} must lie on the link, in [0, {lengths[i]}]"
                )
        if self.inertias is None:
            inertias = tuple(m * l * l / 12.0 for m, l in zip(masses, lengths, strict=True))
        else:
            inertias = _floats("arm.inertias", self.inertias, n)
            for i in range(n):
                _positive(f"arm.inertias[{i}]", inertias[i], allow_zero=True)
        listed = _sequence("arm.passive", self.passive)
        passive = tuple(sorted({self._joint_index(p, n) for p in listed}))
        if len(passive) != len(listed):
            raise ScenarioError(f"arm.passive lists a joint twice: {list(self.passive)}")
        if not passive:
            raise ScenarioError("arm.passive is empty: an underactuated arm needs a passive joint")
        if len(passive) == n:
            raise ScenarioError("arm.passive lists every joint: at least one must be actuated")
        object.__setattr__(self, "masses", masses)
        object.__setattr__(self, "lengths", lengths)
        object.__setattr__(self, "com", com)
        object.__setattr__(self, "inertias", inertias)
        object.__setattr__(self, "passive", passive)

    @staticmethod
    def _joint_index(value: Any, n: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"arm.passive must hold joint indices (ints), got {value!r}")
        if not 0 <= value < n:
            raise ScenarioError(f"arm.passive index {value} is not a joint of a {n}-link arm")
        return int(value)

    @property
    def n_joints(self) -> int:
        return len(self.masses)

    @property
    def active(self) -> tuple[int, ...]:
        """0-based indices of the actuated joints."""
        return tuple(i for i in range(self.n_joints) if i not in self.passive)

    @property
    def reach(self) -> float:
        """Distance from the base to the tip of the straightened arm [m]."""
        return float(sum(self.lengths))


# --------------------------------------------------------------------------------------
# Obstacles
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Motion:
    """How an obstacle moves: a rigid translation ``offset(t)`` of its reference shape.

    Attributes:
        kind: ``"static"``; ``"linear"`` with ``offset(t) = velocity * t``; or ``"periodic"``
            with ``offset(t) = amplitude * sin(2 pi frequency t + phase)``.
        velocity: [m/s], for ``"linear"``.
        amplitude: [m], for ``"periodic"``.
        frequency: [Hz], for ``"periodic"``.
        phase: [rad], for ``"periodic"``.
    """

    kind: Literal["static", "linear", "periodic"] = "static"
    velocity: tuple[float, float] = (0.0, 0.0)
    amplitude: tuple[float, float] = (0.0, 0.0)
    frequency: float = 0.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("static", "linear", "periodic"):
            raise ScenarioError(
                f"motion.kind must be 'static', 'linear' or 'periodic', got {self.kind!r}"
            )
        object.__setattr__(self, "velocity", _point("motion.velocity", self.velocity))
        object.__setattr__(self, "amplitude", _point("motion.amplitude", self.amplitude))
        object.__setattr__(
            self, "frequency", _positive("motion.frequency", self.frequency, allow_zero=True)
        )
        object.__setattr__(self, "phase", _floats("motion.phase", [self.phase], 1)[0])
        if self.kind == "periodic" and self.frequency == 0.0:
            raise ScenarioError("motion.frequency must be positive for a periodic motion")

    @property
    def is_static(self) -> bool:
        return self.kind == "static"

    def offset(self, t: float) -> tuple[float, float]:
        """Displacement of the obstacle from its reference position at time ``t`` [m]."""
        if self.kind == "linear":
            return (self.velocity[0] * t, self.velocity[1] * t)
        if self.kind == "periodic":
            s = math.sin(2.0 * math.pi * self.frequency * t + self.phase)
            return (self.amplitude[0] * s, self.amplitude[1] * s)
        return (0.0, 0.0)

    def velocity_at(self, t: float) -> tuple[float, float]:
        """Velocity of the obstacle at time ``t`` [m/s]."""
        if self.kind == "linear":
            return self.velocity
        if self.kind == "periodic":
            w = 2.0 * math.pi * self.frequency
            c = w * math.cos(w * t + self.phase)
            return (self.amplitude[0] * c, self.amplitude[1] * c)
        return (0.0, 0.0)


STATIC = Motion()


@dataclass(frozen=True)
class Circle:
    """A disc: ``center`` [m] and ``radius`` [m] (positive)."""

    center: tuple[float, float]
    radius: float
    motion: Motion = STATIC

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _point("circle.center", self.center))
        object.__setattr__(self, "radius", _positive("circle.radius", self.radius))
        _check_motion(self)


@dataclass(frozen=True)
class Segment:
    """A capsule: the segment from ``a`` to ``b`` [m] thickened by ``radius`` [m] (may be 0)."""

    a: tuple[float, float]
    b: tuple[float, float]
    radius: float = 0.0
    motion: Motion = STATIC

    def __post_init__(self) -> None:
        a = _point("segment.a", self.a)
        b = _point("segment.b", self.b)
        if a == b:
            raise ScenarioError(f"segment.a and segment.b coincide at {a}")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(
            self, "radius", _positive("segment.radius", self.radius, allow_zero=True)
        )
        _check_motion(self)


@dataclass(frozen=True)
class Polygon:
    """A convex polygon given by its ``vertices`` [m], stored counter-clockwise.

    Clockwise input is reversed; a non-convex or degenerate polygon is an error.
    """

    vertices: tuple[tuple[float, float], ...]
    motion: Motion = STATIC

    def __post_init__(self) -> None:
        listed = _sequence("polygon.vertices", self.vertices)
        vertices = [_point(f"polygon.vertices[{i}]", v) for i, v in enumerate(listed)]
        if len(vertices) < 3:
            raise ScenarioError(f"polygon needs at least 3 vertices, got {len(vertices)}")
        area2 = sum(
            vertices[i][0] * vertices[(i + 1) % len(vertices)][1]
            - vertices[(i + 1) % len(vertices)][0] * vertices[i][1]
            for i in range(len(vertices))
        )
        if abs(area2) < 1e-12:
            raise ScenarioError("polygon is degenerate (zero area)")
        if area2 < 0:
            vertices.reverse()
        k = len(vertices)
        for i in range(k):
            ax, ay = vertices[i]
            bx, by = vertices[(i + 1) % k]
            cx, cy = vertices[(i + 2) % k]
            if (bx - ax) * (cy - by) - (by - ay) * (cx - bx) <= 0.0:
                raise ScenarioError(
                    f"polygon is not strictly convex at vertex {(i + 1) % k}: "
                    f"{vertices[(i + 1) % k]}"
                )
        object.__setattr__(self, "vertices", tuple(vertices))
        _check_motion(self)


Obstacle = Circle | Segment | Polygon
_SHAPES: dict[str, type] = {"circle": Circle, "segment": Segment, "polygon": Polygon}
_SHAPE_NAMES = {cls: name for name, cls in _SHAPES.items()}


def _check_motion(obstacle: Any) -> None:
    if not isinstance(obstacle.motion, Motion):
        raise ScenarioError(f"obstacle motion must be a Motion, got {obstacle.motion!r}")


# --------------------------------------------------------------------------------------
# Controller, virtual spring-damper and limits
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Controller:
    """Gains of the partly stable controllers, eq. (19), and the admissibility threshold.

    Attributes:
        kv: derivative gains kv_i [1/s], one per joint, positive.
        kp: position gains kp_i [1/s^2], one per joint, positive.
        singularity_limit: a PSC is *inadmissible* at a state where its passive block
            amplifies the free coordinates' accelerations by more than this factor,
            ``||M_PF^-1 M_PP||_inf > singularity_limit`` (1 for the PSC that controls every
            actuated joint). See ``docs/physics.md``.
        nominal: ``"setpoint"`` (q_d = goal, constant, the paper's choice) or ``"quintic"``
            (a rest-to-rest quintic from start to goal over ``nominal_duration``, then held).
        nominal_duration: [s], for ``"quintic"``; 0 means the whole horizon.
    """

    kv: tuple[float, ...]
    kp: tuple[float, ...]
    singularity_limit: float = 10.0
    nominal: Literal["setpoint", "quintic"] = "setpoint"
    nominal_duration: float = 0.0

    def __post_init__(self) -> None:
        kv = _floats("controller.kv", self.kv)
        kp = _floats("controller.kp", self.kp, len(kv))
        for i in range(len(kv)):
            _positive(f"controller.kv[{i}]", kv[i])
            _positive(f"controller.kp[{i}]", kp[i])
        limit = _positive("controller.singularity_limit", self.singularity_limit)
        if limit < 1.0:
            raise ScenarioError(
                f"controller.singularity_limit must be at least 1 (got {limit}): "
                "otherwise even the PSC that controls every actuated joint is inadmissible"
            )
        if self.nominal not in ("setpoint", "quintic"):
            raise ScenarioError(
                f"controller.nominal must be 'setpoint' or 'quintic', got {self.nominal!r}"
            )
        duration = _positive("controller.nominal_duration", self.nominal_duration, allow_zero=True)
        object.__setattr__(self, "kv", kv)
        object.__setattr__(self, "kp", kp)
        object.__setattr__(self, "singularity_limit", limit)
        object.__setattr__(self, "nominal_duration", duration)


@dataclass(frozen=True)
class VirtualSpringDamper:
    """The virtual spring-damper model (VSDM) of eq. (15)-(18).

    Attributes:
        danger_distance: d_r [m], the stand-off distance of the dangerous zone.
        stiffness: k_i [N/m].
        damping: k_p [N s/m].
        model: ``"jacobian"`` (default): the force F n acts at the closest link point Q and
            enters every joint through J_Q^T. ``"paper"``: eq. (18) literally, the moment
            F |A_i Q| sin(beta) acting on the nearest passive joint only.
    """

    danger_distance: float = 0.10
    stiffness: float = 0.3
    damping: float = 0.2
    model: Literal["jacobian", "paper"] = "jacobian"

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "danger_distance", _positive("vsdm.danger_distance", self.danger_distance)
        )
        object.__setattr__(
            self, "stiffness", _positive("vsdm.stiffness", self.stiffness, allow_zero=True)
        )
        object.__setattr__(
            self, "damping", _positive("vsdm.damping", self.damping, allow_zero=True)
        )
        if self.model not in ("jacobian", "paper"):
            raise ScenarioError(f"vsdm.model must be 'jacobian' or 'paper', got {self.model!r}")


@dataclass(frozen=True)
class Limits:
    """When a rollout counts as *diverged* (a runaway state), and the observation range.

    Attributes:
        max_speed: a speed error ``|qdot_i - qdot_d,i(t)|`` above this [rad/s] ends the
            rollout as "diverged" (for the paper's set point, simply ``|qdot_i|``).
        max_angle_error: an angle error ``|q_i - q_d,i(t)|`` above this [rad] ends the
            rollout as "diverged".
        sensing_range: obstacle features in the observation are clipped to this [m].
        torque: the physical plant's motor torque limits [N m], one per actuated joint,
            each > 0: a motor's torque saturates at +-limit. Empty (the default) means
            none. Only the physical plant has motors (``Scenario.plant``).

    Together with the cost weights they bound the cost of one step of any rollout that is
    still running, which is what the failure penalty charges (see ``ua_env.physics.outcome``).
    """

    max_speed: float = 50.0
    max_angle_error: float = 2.0 * math.pi
    sensing_range: float = 1.0
    torque: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        torque = _floats("limits.torque", self.torque)
        for i, limit in enumerate(torque):
            _positive(f"limits.torque[{i}]", limit)
        object.__setattr__(self, "torque", torque)
        object.__setattr__(self, "max_speed", _positive("limits.max_speed", self.max_speed))
        object.__setattr__(
            self, "max_angle_error", _positive("limits.max_angle_error", self.max_angle_error)
        )
        object.__setattr__(
            self, "sensing_range", _positive("limits.sensing_range", self.sensing_range)
        )


# --------------------------------------------------------------------------------------
# The scenario
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Scenario:
    """One planning problem: arm, obstacles, controllers, start, goal, time grid and cost.

    Attributes:
        name: a short identifier (``"paper"``).
        arm: the :class:`Arm`.
        obstacles: a tuple of :class:`Circle`, :class:`Segment` and :class:`Polygon`.
        controller: the PSC gains and admissibility threshold, :class:`Controller`.
        vsdm: the virtual spring-damper constants, :class:`VirtualSpringDamper`.
        start: initial state x_0 (2n entries: angles [rad], then rates [rad/s]).
        goal: desired final state x_d (2n entries).
        weights: the diagonal of W in eq. (21) (2n entries, positive).
        horizon: T [s].
        time_step: the RK4 step h [s]; ``horizon / time_step`` must be an integer N.
        switch_interval: how long each PSC choice is held [s]; it must divide the horizon
            into an integer number K of intervals of an integer number of steps.
        limits: divergence bounds, sensing range and motor limits, :class:`Limits`.
        description: free text.
        plant: how the arm executes the controller (docs/robustness.md): ``"paper"`` (the
            default, the paper's eq. (16): the virtual force acts on every joint, the
            passive ones included) or ``"physical"`` (motors deliver the controller's
            actuated torques, saturated at ``limits.torque``; nothing acts on a passive
            joint).
    """

    name: str
    arm: Arm
    obstacles: tuple[Obstacle, ...]
    controller: Controller
    vsdm: VirtualSpringDamper
    start: tuple[float, ...]
    goal: tuple[float, ...]
    weights: tuple[float, ...]
    horizon: float = 10.0
    time_step: float = 0.01
    switch_interval: float = 0.5
    limits: Limits = field(default_factory=Limits)
    description: str = ""
    plant: Literal["paper", "physical"] = "paper"

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ScenarioError(f"name must be a non-empty string, got {self.name!r}")
        self._check_plant()
        if not isinstance(self.arm, Arm):
            raise ScenarioError(f"arm must be an Arm, got {type(self.arm).__name__}")
        n = self.arm.n_joints
        obstacles = tuple(self.obstacles)
        for i, obstacle in enumerate(obstacles):
            if not isinstance(obstacle, Circle | Segment | Polygon):
                raise ScenarioError(
                    f"obstacles[{i}] must be a Circle, Segment or Polygon, "
                    f"got {type(obstacle).__name__}"
                )
        object.__setattr__(self, "obstacles", obstacles)
        if len(self.controller.kv) != n:
            raise ScenarioError(
                f"controller.kv has {len(self.controller.kv)} gains for a {n}-joint arm"
            )
        object.__setattr__(self, "start", _floats("start", self.start, 2 * n))
        object.__setattr__(self, "goal", _floats("goal", self.goal, 2 * n))
        weights = _floats("weights", self.weights, 2 * n)
        for i, w in enumerate(weights):
            _positive(f"weights[{i}]", w)
        object.__setattr__(self, "weights", weights)
        horizon = _positive("horizon", self.horizon)
        dt = _positive("time_step", self.time_step)
        interval = _positive("switch_interval", self.switch_interval)
        object.__setattr__(self, "horizon", horizon)
        object.__setattr__(self, "time_step", dt)
        object.__setattr__(self, "switch_interval", interval)
        steps = _whole_ratio("horizon / time_step", horizon, dt)
        per_interval = _whole_ratio("switch_interval / time_step", interval, dt)
        _whole_ratio("horizon / switch_interval", steps, per_interval)
        if self.controller.nominal_duration > horizon:
            raise ScenarioError(
                f"controller.nominal_duration {self.controller.nominal_duration} s exceeds "
                f"the horizon {horizon} s"
            )
        for q_name, state in (("start", self.start), ("goal", self.goal)):
            for i in range(n):
                if abs(state[i] - self.goal[i]) > self.limits.max_angle_error:
                    raise ScenarioError(
                        f"{q_name}[{i}] is farther than limits.max_angle_error from the goal"
                    )
            for i in range(n, 2 * n):
                if abs(state[i]) > self.limits.max_speed:
                    raise ScenarioError(f"{q_name}[{i}] exceeds limits.max_speed")
        # Imported here: ua_env.scenarios.scene imports this module (and pymunk) itself.
        from ua_env.scenarios.scene import check_scenario_geometry

        check_scenario_geometry(self)

    def _check_plant(self) -> None:
        """The plant and its motor limits (docs/robustness.md)."""
        if self.plant not in ("paper", "physical"):
            raise ScenarioError(f"plant must be 'paper' or 'physical', got {self.plant!r}")
        if not isinstance(self.limits, Limits) or not isinstance(self.arm, Arm):
            return  # reported by the checks below
        torque = self.limits.torque
        if torque and self.plant != "physical":
            raise ScenarioError(
                "limits.torque needs plant = 'physical': the paper plant has no motors"
            )
        actuated = len(self.arm.active)
        if torque and len(torque) != actuated:
            raise ScenarioError(
                f"limits.torque must have one limit per actuated joint ({actuated}), "
                f"got {len(torque)}"
            )

    # Derived quantities -------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return self.arm.n_joints

    @property
    def n_steps(self) -> int:
        """N, the number of RK4 steps over the horizon."""
        return round(self.horizon / self.time_step)

    @property
    def steps_per_interval(self) -> int:
        return round(self.switch_interval / self.time_step)

    @property
    def n_intervals(self) -> int:
        """K, the number of switching intervals (genes of a GA chromosome)."""
        return self.n_steps // self.steps_per_interval

    @property
    def has_moving_obstacles(self) -> bool:
        return any(not o.motion.is_static for o in self.obstacles)

    # Serialisation ------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A plain dict (the TOML file's content) that :meth:`from_dict` reads back."""
        arm: dict[str, Any] = {
            "masses": list(self.arm.masses),
            "lengths": list(self.arm.lengths),
            "com": list(self.arm.com),
            "inertias": list(self.arm.inertias or ()),
            "passive": list(self.arm.passive),
        }
        return {
            "name": self.name,
            "description": self.description,
            "horizon": self.horizon,
            "time_step": self.time_step,
            "switch_interval": self.switch_interval,
            "start": list(self.start),
            "goal": list(self.goal),
            "weights": list(self.weights),
            "arm": arm,
            "controller": _lists(dataclasses.asdict(self.controller)),
            "vsdm": _lists(dataclasses.asdict(self.vsdm)),
            "limits": {k: v for k, v in _lists(dataclasses.asdict(self.limits)).items() if v != []},
            "plant": self.plant,
            "obstacles": [_obstacle_to_dict(o) for o in self.obstacles],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "scenario") -> Scenario:
        """Build a scenario from the TOML table layout; unknown keys are errors."""
        top = [
            "name", "description", "horizon", "time_step", "switch_interval", "start",
            "goal", "weights", "arm", "controller", "vsdm", "limits", "obstacles", "plant",
        ]  # fmt: skip
        _check_keys(source, data, top)
        for key in ("name", "arm", "controller", "start", "goal", "weights"):
            if key not in data:
                raise ScenarioError(f"{source} is missing the required key {key!r}")
        arm_data = _table(data, "arm")
        _check_keys("[arm]", arm_data, ["masses", "lengths", "com", "inertias", "passive"])
        for key in ("masses", "lengths", "com", "passive"):
            if key not in arm_data:
                raise ScenarioError(f"[arm] is missing the required key {key!r}")
        inertias = arm_data.get("inertias")
        arm = Arm(
            masses=arm_data["masses"],
            lengths=arm_data["lengths"],
            com=arm_data["com"],
            passive=arm_data["passive"],
            inertias=inertias if inertias else None,
        )
        controller = _build(Controller, "[controller]", _table(data, "controller"))
        vsdm = _build(VirtualSpringDamper, "[vsdm]", _table(data, "vsdm", {}))
        limits = _build(Limits, "[limits]", _table(data, "limits", {}))
        raw_obstacles = data.get("obstacles", [])
        if not isinstance(raw_obstacles, list):
            raise ScenarioError("obstacles must be an array of tables ([[obstacles]])")
        obstacles = tuple(_obstacle_from_dict(i, o) for i, o in enumerate(raw_obstacles))
        kwargs = {k: data[k] for k in ("horizon", "time_step", "switch_interval") if k in data}
        return cls(
            name=data["name"],
            description=data.get("description", ""),
            arm=arm,
            obstacles=obstacles,
            controller=controller,
            vsdm=vsdm,
            limits=limits,
            start=data["start"],
            goal=data["goal"],
            weights=data["weights"],
            plant=data.get("plant", "paper"),
            **kwargs,
        )


def _lists(table: dict[str, Any]) -> dict[str, Any]:
    """The table with tuples as lists, as TOML and JSON give them back."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in table.items()}


def _whole_ratio(name: str, numerator: float, denominator: float) -> int:
    ratio = numerator / denominator
    whole = round(ratio)
    if whole < 1 or abs(ratio - whole) > 1e-9 * max(1.0, ratio):
        raise ScenarioError(f"{name} = {ratio:g} must be a positive whole number")
    return whole


def _table(data: Mapping[str, Any], key: str, default: Any = None) -> Mapping[str, Any]:
    value = data.get(key, default)
    if not isinstance(value, Mapping):
        raise ScenarioError(f"[{key}] must be a table, got {value!r}")
    return value


def _build(cls: type, section: str, data: Mapping[str, Any]) -> Any:
    names = [f.name for f in dataclasses.fields(cls)]
    _check_keys(section, data, names)
    try:
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})
    except TypeError as exc:  # a required field is missing
        raise ScenarioError(f"{section}: {exc}") from None


def _obstacle_to_dict(obstacle: Obstacle) -> dict[str, Any]:
    out: dict[str, Any] = {"shape": _SHAPE_NAMES[type(obstacle)]}
    for f in dataclasses.fields(obstacle):
        value = getattr(obstacle, f.name)
        if f.name == "motion":
            if not value.is_static:
                out["motion"] = {
                    k: list(v) if isinstance(v, tuple) else v
                    for k, v in dataclasses.asdict(value).items()
                }
        elif f.name == "vertices":
            out[f.name] = [list(v) for v in value]
        else:
            out[f.name] = list(value) if isinstance(value, tuple) else value
    return out


def _obstacle_from_dict(index: int, data: Any) -> Obstacle:
    section = f"obstacles[{index}]"
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{section} must be a table")
    shape = data.get("shape")
    if shape not in _SHAPES:
        raise ScenarioError(f"{section}.shape must be one of {sorted(_SHAPES)}, got {shape!r}")
    cls = _SHAPES[shape]
    fields = {k: v for k, v in data.items() if k != "shape"}
    _check_keys(section, fields, [f.name for f in dataclasses.fields(cls)])
    if "motion" in fields:
        fields["motion"] = _build(Motion, f"{section}.motion", _table(fields, "motion"))
    if "vertices" in fields:
        fields["vertices"] = _sequence(f"{section}.vertices", fields["vertices"])
    try:
        return cls(**fields)
    except TypeError as exc:
        raise ScenarioError(f"{section}: {exc}") from None


# --------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------


def builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped with ua-env (the files in ``ua_env/scenarios``)."""
    folder = resources.files("ua_env") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_scenario(name_or_path: str | Path | Scenario) -> Scenario:
    """Load a built-in scenario by name (``"paper"``) or a scenario TOML file by path.

    A :class:`Scenario` passes through unchanged, so every API that takes a scenario
    accepts a name, a path or the object itself.
    """
    if isinstance(name_or_path, Scenario):
        return name_or_path
    if not isinstance(name_or_path, str | Path):
        raise TypeError(
            f"expected a scenario name, a path or a Scenario, got {type(name_or_path).__name__}"
        )
    text_name = str(name_or_path)
    path = Path(name_or_path)
    if text_name in builtin_scenarios():
        resource = resources.files("ua_env") / "scenarios" / f"{text_name}.toml"
        text, source = resource.read_text(encoding="utf-8"), f"built-in scenario {text_name!r}"
    elif path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise FileNotFoundError(f"scenario file {str(path)!r} does not exist")
        text, source = path.read_text(encoding="utf-8"), str(path)
    else:
        raise ScenarioError(
            f"unknown scenario {text_name!r}: not a built-in ({', '.join(builtin_scenarios())}) "
            "and not a .toml file"
        )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source} is not valid TOML: {exc}") from None
    return Scenario.from_dict(data, source=source)


def save_scenario(scenario: Scenario, path: str | Path) -> Path:
    """Write ``scenario`` as TOML to ``path``; :func:`load_scenario` reads it back equal."""
    path = Path(path)
    path.write_text(tomli_w.dumps(scenario.to_dict()), encoding="utf-8")
    return path
