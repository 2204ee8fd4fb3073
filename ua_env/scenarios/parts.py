"""The parts of a scenario: the arm, the obstacles and their motion, the controller gains, the
virtual spring-damper and the limits, as frozen dataclasses that validate themselves.

:class:`~ua_env.scenarios.definition.Scenario` puts them together; the conventions (units,
0-based joints, relative angles) are listed in :mod:`ua_env.scenarios.scenario`. Every check
raises :class:`ScenarioError` naming the offending field.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from ua_env.io.checks import check_int

__all__ = [
    "Arm",
    "Circle",
    "Controller",
    "Limits",
    "MAX_MAGNITUDE",
    "Motion",
    "Obstacle",
    "Polygon",
    "ScenarioError",
    "Segment",
    "SHAPES",
    "SHAPE_NAMES",
    "VirtualSpringDamper",
    "check_floats",
    "check_keys",
    "check_positive",
    "check_sequence",
    "read_table",
]


class ScenarioError(ValueError):
    """A scenario (or scenario file) is malformed or unphysical. The message names the field."""


#: The largest size any number of a scenario may have, and that its derived quantities (the
#: arm's inertia, the failure-score bound) may reach: see ``docs/scenario_format.md``,
#: "Limits". Far beyond any physical arm; small enough that the products the dynamics and
#: the cost form of two or three such numbers stay finite in double precision.
MAX_MAGNITUDE = 1e100


# --------------------------------------------------------------------------------------
# Small validation helpers. They raise ScenarioError naming the offending field.
# --------------------------------------------------------------------------------------


def _is_real(value: Any) -> bool:
    """Whether ``value`` is a real number, Python's or numpy's, and not a bool."""
    # Plain floats and ints, nearly every number a scenario holds, skip the ABC check:
    # isinstance against numbers.Real was a quarter of the cost of validating a drawn
    # layout, which a randomised env does at every reset.
    if type(value) is float or type(value) is int:
        return True
    return not isinstance(value, bool) and isinstance(value, numbers.Real)


def _number(name: str, value: Any) -> float:
    """``value`` as a float if it is a real number (Python or numpy; not a bool, not a string)
    that is finite and at most :data:`MAX_MAGNITUDE` in size; else an error naming ``name``."""
    if not _is_real(value):
        raise ScenarioError(f"{name} must be a number, got {value!r}")
    return _bounded(name, value)


def _bounded(name: str, value: Any) -> float:
    """A real ``value`` as a float if it is finite and at most :data:`MAX_MAGNITUDE` in
    size; else an error naming ``name``."""
    v = float(value)
    if not math.isfinite(v):
        raise ScenarioError(f"{name} must be finite, got {value!r}")
    if abs(v) > MAX_MAGNITUDE:
        raise ScenarioError(f"{name} = {v:g} is beyond the limit of {MAX_MAGNITUDE:g} in size")
    return v


def check_floats(name: str, values: Any, length: int | None = None) -> tuple[float, ...]:
    if isinstance(values, (str, bytes)) or not isinstance(values, Sequence | tuple | list):
        try:
            values = list(values)
        except TypeError:
            raise ScenarioError(f"{name} must be a list of numbers, got {values!r}") from None
    out = []
    for i, v in enumerate(values):
        if not _is_real(v):
            raise ScenarioError(f"{name} must hold numbers, got {v!r}")
        out.append(_bounded(f"{name}[{i}]", v))
    if length is not None and len(out) != length:
        raise ScenarioError(f"{name} must have {length} entries, got {len(out)}")
    return tuple(out)


def check_sequence(name: str, values: Any) -> tuple:
    """``values`` as a tuple; a scalar or a string is an error naming the field."""
    if isinstance(values, str | bytes):
        raise ScenarioError(f"{name} must be a list, got {values!r}")
    try:
        return tuple(values)
    except TypeError:
        raise ScenarioError(f"{name} must be a list, got {values!r}") from None


def _point(name: str, value: Any) -> tuple[float, float]:
    x, y = check_floats(name, value, 2)
    return (x, y)


def check_positive(name: str, value: Any, *, allow_zero: bool = False) -> float:
    v = _number(name, value)
    if v < 0 or (v == 0 and not allow_zero):
        bound = "non-negative" if allow_zero else "positive"
        raise ScenarioError(f"{name} must be {bound} and finite, got {value!r}")
    return v


def check_keys(section: str, data: Mapping[str, Any], allowed: Sequence[str]) -> None:
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise ScenarioError(
            f"unknown key(s) {unknown} in {section}; allowed keys are {sorted(allowed)}"
        )


def read_table(cls, data: Any, section: str):
    """The opening of a table dataclass's ``from_dict``: ``data`` itself if it already is
    a ``cls``; else its entries, arrays as tuples, once ``data`` is checked to be a table
    (``ScenarioError`` naming ``section`` otherwise) whose keys are fields of ``cls``."""
    if isinstance(data, cls):
        return data
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{section} must be a table, got {data!r}")
    check_keys(section, data, [f.name for f in dataclasses.fields(cls)])
    return {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}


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
        masses = check_floats("arm.masses", self.masses)
        n = len(masses)
        if n < 2:
            raise ScenarioError(f"arm must have at least 2 links, got {n}")
        lengths = check_floats("arm.lengths", self.lengths, n)
        com = check_floats("arm.com", self.com, n)
        for i in range(n):
            check_positive(f"arm.masses[{i}]", masses[i])
            check_positive(f"arm.lengths[{i}]", lengths[i])
            if not 0.0 <= com[i] <= lengths[i]:
                raise ScenarioError(
                    f"arm.com[{i}] = {com[i]} must lie on the link, in [0, {lengths[i]}]"
                )
        if self.inertias is None:
            inertias = tuple(m * l * l / 12.0 for m, l in zip(masses, lengths, strict=True))
        else:
            inertias = check_floats("arm.inertias", self.inertias, n)
            for i in range(n):
                check_positive(f"arm.inertias[{i}]", inertias[i], allow_zero=True)
        listed = check_sequence("arm.passive", self.passive)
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
        value = check_int("arm.passive (joint indices)", value, error=ScenarioError)
        if not 0 <= value < n:
            raise ScenarioError(f"arm.passive index {value} is not a joint of a {n}-link arm")
        return value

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
            self, "frequency", check_positive("motion.frequency", self.frequency, allow_zero=True)
        )
        object.__setattr__(self, "phase", check_floats("motion.phase", [self.phase], 1)[0])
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
        object.__setattr__(self, "radius", check_positive("circle.radius", self.radius))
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
            self, "radius", check_positive("segment.radius", self.radius, allow_zero=True)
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
        listed = check_sequence("polygon.vertices", self.vertices)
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
SHAPES: dict[str, type] = {"circle": Circle, "segment": Segment, "polygon": Polygon}
SHAPE_NAMES = {cls: name for name, cls in SHAPES.items()}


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
        kv = check_floats("controller.kv", self.kv)
        kp = check_floats("controller.kp", self.kp)
        if len(kv) != len(kp):
            raise ScenarioError(
                f"controller.kv has {len(kv)} gains and controller.kp {len(kp)}: give one of "
                "each per joint"
            )
        for i in range(len(kv)):
            check_positive(f"controller.kv[{i}]", kv[i])
            check_positive(f"controller.kp[{i}]", kp[i])
        limit = check_positive("controller.singularity_limit", self.singularity_limit)
        if limit < 1.0:
            raise ScenarioError(
                f"controller.singularity_limit must be at least 1 (got {limit}): "
                "otherwise even the PSC that controls every actuated joint is inadmissible"
            )
        if self.nominal not in ("setpoint", "quintic"):
            raise ScenarioError(
                f"controller.nominal must be 'setpoint' or 'quintic', got {self.nominal!r}"
            )
        duration = check_positive(
            "controller.nominal_duration", self.nominal_duration, allow_zero=True
        )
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
            self, "danger_distance", check_positive("vsdm.danger_distance", self.danger_distance)
        )
        object.__setattr__(
            self, "stiffness", check_positive("vsdm.stiffness", self.stiffness, allow_zero=True)
        )
        object.__setattr__(
            self, "damping", check_positive("vsdm.damping", self.damping, allow_zero=True)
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
        torque = check_floats("limits.torque", self.torque)
        for i, limit in enumerate(torque):
            check_positive(f"limits.torque[{i}]", limit)
        object.__setattr__(self, "torque", torque)
        object.__setattr__(self, "max_speed", check_positive("limits.max_speed", self.max_speed))
        object.__setattr__(
            self, "max_angle_error", check_positive("limits.max_angle_error", self.max_angle_error)
        )
        object.__setattr__(
            self, "sensing_range", check_positive("limits.sensing_range", self.sensing_range)
        )
