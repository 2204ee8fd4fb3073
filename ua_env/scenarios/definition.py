"""The :class:`Scenario` dataclass: one planning problem, validated on construction, and its
table layout (:meth:`Scenario.to_dict` / :meth:`Scenario.from_dict`, the content of a TOML
file; reading and writing files is :mod:`ua_env.scenarios.toml_io`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import MISSING, dataclass, field
from typing import Any, Literal

from ua_env.io.names import check_label
from ua_env.scenarios.bounds import check_obstacle_count, check_scenario_bounds, check_step_count
from ua_env.scenarios.parts import (
    SHAPE_NAMES,
    SHAPES,
    Arm,
    Circle,
    Controller,
    Limits,
    Motion,
    Obstacle,
    Polygon,
    ScenarioError,
    Segment,
    VirtualSpringDamper,
    check_floats,
    check_keys,
    check_positive,
    check_sequence,
)
from ua_env.scenarios.plant import Disturbances, Plant, check_draws
from ua_env.scenarios.scene import check_scenario_geometry
from ua_env.scenarios.uncertainty import Uncertainty

__all__ = ["Scenario"]


@dataclass(frozen=True)
class _Key:
    """How one field of :class:`Scenario` is a key of its table (the TOML file)."""

    write: Callable[[Any], Any]  # the field's value -> the table's
    read: Callable[[str, Any, str], Any]  # (key, table's value, source) -> the argument
    absent: Any  # the table's value when the key is missing; MISSING: the field's default
    omit_default: bool  # to_dict leaves the key out while the field has its default


def _key(
    write: Callable[[Any], Any] = lambda value: value,
    read: Callable[[str, Any, str], Any] = lambda key, value, source: value,
    *,
    absent: Any = MISSING,
    omit_default: bool = False,
) -> dict[str, _Key]:
    return {"key": _Key(write, read, absent, omit_default)}


def _lists(table: dict[str, Any]) -> dict[str, Any]:
    """The table with tuples as lists, as TOML and JSON give them back."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in table.items()}


def _table_of(part: Any) -> dict[str, Any]:
    return _lists(dataclasses.asdict(part))


def _limits_table(limits: Limits) -> dict[str, Any]:
    # Empty limits (no torque limits) are left out, as the files were before they existed.
    return {k: v for k, v in _table_of(limits).items() if v != []}


def _reader(cls: type) -> Callable[[str, Any, str], Any]:
    """Reads the table of key ``key`` into a ``cls`` (a frozen part of the scenario)."""
    return lambda key, value, source: _build(cls, f"[{key}]", _table(key, value))


def _arm_table(arm: Arm) -> dict[str, Any]:
    return {
        "masses": list(arm.masses),
        "lengths": list(arm.lengths),
        "com": list(arm.com),
        "inertias": list(arm.inertias or ()),
        "passive": list(arm.passive),
    }


def _arm_from_table(key: str, value: Any, source: str) -> Arm:
    table = _table(key, value)
    check_keys(f"[{key}]", table, ["masses", "lengths", "com", "inertias", "passive"])
    for name in ("masses", "lengths", "com", "passive"):
        if name not in table:
            raise ScenarioError(f"[{key}] is missing the required key {name!r}")
    inertias = table.get("inertias")
    return Arm(
        masses=table["masses"],
        lengths=table["lengths"],
        com=table["com"],
        passive=table["passive"],
        inertias=inertias if inertias else None,
    )


def _obstacles_to_list(obstacles: tuple[Obstacle, ...]) -> list[dict[str, Any]]:
    return [_obstacle_to_dict(o) for o in obstacles]


def _obstacles_from_list(key: str, value: Any, source: str) -> tuple[Obstacle, ...]:
    if not isinstance(value, list):
        raise ScenarioError(f"{key} must be an array of tables ([[{key}]])")
    check_obstacle_count(len(value), f"{source} {key}")  # before building them
    return tuple(_obstacle_from_dict(i, o) for i, o in enumerate(value))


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
        goal_tolerance: the largest final angle error that counts as reaching the goal [rad]:
            a rollout *reaches the goal* when it completes (no failure) and ends with
            ``max_i |q_i(T) - q_d,i| <= goal_tolerance``. Default 0.05 rad (2.9 degrees): the
            paper's own result ends 0.042 rad away and counts; why this value,
            docs/outcomes.md ("Reaching the goal"). ``inf`` counts every completed rollout,
            as versions before 2026-12 did. A completed rollout that misses the goal scores
            above every one that reaches it (:mod:`ua_env.physics.outcome`).
        plant: how the arm executes the controller (docs/robustness.md): ``"paper"`` (the
            default, the paper's eq. (16): the virtual force acts on every joint, the
            passive ones included) or ``"physical"`` (motors deliver the controller's
            actuated torques, saturated at ``limits.torque``; nothing acts on a passive
            joint).
        uncertainty: how far the true plant may differ from this nominal scenario, an
            :class:`~ua_env.scenarios.uncertainty.Uncertainty` (the ``[uncertainty]``
            table; docs/robustness.md). The default, all zero, is the nominal plant; a
            non-zero one needs ``plant = "physical"``. It is data for
            :func:`ua_env.sample_models` and :func:`ua_env.evaluate_robustness`: a plain
            rollout always runs the nominal plant.
        disturbances: what acts on this scenario's physical plant beyond its rigid-body arm
            (the ``[disturbances]`` table: friction, noise, the digital controller, torque
            pulses, Coulomb friction), a :class:`~ua_env.scenarios.plant.Disturbances`;
            every rollout of the scenario runs with them, and its sampled true plants draw
            the ``[uncertainty]`` ranges on top of them. The default adds nothing; anything
            else needs ``plant = "physical"`` (docs/robustness.md, "The digital controller").
    """

    name: str = field(metadata=_key())
    arm: Arm = field(metadata=_key(write=_arm_table, read=_arm_from_table))
    obstacles: tuple[Obstacle, ...] = field(
        metadata=_key(write=_obstacles_to_list, read=_obstacles_from_list, absent=[])
    )
    controller: Controller = field(metadata=_key(write=_table_of, read=_reader(Controller)))
    vsdm: VirtualSpringDamper = field(
        metadata=_key(write=_table_of, read=_reader(VirtualSpringDamper), absent={})
    )
    start: tuple[float, ...] = field(metadata=_key(write=list))
    goal: tuple[float, ...] = field(metadata=_key(write=list))
    weights: tuple[float, ...] = field(metadata=_key(write=list))
    horizon: float = field(default=10.0, metadata=_key())
    time_step: float = field(default=0.01, metadata=_key())
    switch_interval: float = field(default=0.5, metadata=_key())
    limits: Limits = field(
        default_factory=Limits, metadata=_key(write=_limits_table, read=_reader(Limits))
    )
    description: str = field(default="", metadata=_key())
    # Always written: a scenario's digest (the leaderboard's job key) then says which
    # success rule its rows were scored with.
    goal_tolerance: float = field(default=0.05, metadata=_key())
    # Written only where they differ from the defaults, so that the files (and the digests
    # of the leaderboard's results) of paper-plant scenarios stay as they were.
    plant: Literal["paper", "physical"] = field(default="paper", metadata=_key(omit_default=True))
    uncertainty: Uncertainty = field(
        default_factory=Uncertainty,
        metadata=_key(
            write=Uncertainty.to_dict,
            read=lambda key, value, source: Uncertainty.from_dict(value, section=f"[{key}]"),
            omit_default=True,
        ),
    )
    disturbances: Disturbances = field(
        default_factory=Disturbances,
        metadata=_key(
            write=Disturbances.to_dict,
            read=lambda key, value, source: Disturbances.from_dict(value, section=f"[{key}]"),
            omit_default=True,
        ),
    )

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ScenarioError(f"name must be a non-empty string, got {self.name!r}")
        check_label("name", self.name, error=ScenarioError)
        self._check_plant()
        if not isinstance(self.description, str):
            raise ScenarioError(f"description must be a string, got {self.description!r}")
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
        object.__setattr__(self, "start", check_floats("start", self.start, 2 * n))
        object.__setattr__(self, "goal", check_floats("goal", self.goal, 2 * n))
        weights = check_floats("weights", self.weights, 2 * n)
        for i, w in enumerate(weights):
            check_positive(f"weights[{i}]", w)
        object.__setattr__(self, "weights", weights)
        tolerance = self.goal_tolerance
        if isinstance(tolerance, bool) or not isinstance(tolerance, int | float) or not (
            tolerance > 0
        ):
            raise ScenarioError(
                f"goal_tolerance must be a positive number of radians (inf: no goal), "
                f"got {tolerance!r}"
            )
        object.__setattr__(self, "goal_tolerance", float(tolerance))
        horizon = check_positive("horizon", self.horizon)
        dt = check_positive("time_step", self.time_step)
        interval = check_positive("switch_interval", self.switch_interval)
        object.__setattr__(self, "horizon", horizon)
        object.__setattr__(self, "time_step", dt)
        object.__setattr__(self, "switch_interval", interval)
        check_step_count(horizon, dt)  # before rounding: a tiny time_step gives inf
        steps = _whole_ratio("horizon / time_step", horizon, dt)
        per_interval = _whole_ratio("switch_interval / time_step", interval, dt)
        _whole_ratio("horizon / switch_interval", steps, per_interval)
        self.disturbances.check_for(n, len(obstacles), dt)
        check_draws(self.uncertainty, self.disturbances, dt)  # every draw, at load
        if self.controller.nominal_duration > horizon:
            raise ScenarioError(
                f"controller.nominal_duration {self.controller.nominal_duration} s exceeds "
                f"the horizon {horizon} s"
            )
        if 0.0 < self.controller.nominal_duration < dt:  # the quintic divides by it
            raise ScenarioError(
                f"controller.nominal_duration {self.controller.nominal_duration:g} s is shorter "
                f"than one time_step ({dt:g} s): give 0 (the whole horizon) or at least one step"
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
        # --- the documented limits (steps, PSCs, obstacles, magnitudes): ua_env/scenarios/bounds.py
        check_scenario_bounds(self)  # before the geometry check, which is work per obstacle
        # ------------------------------------------------------------------------------------
        check_scenario_geometry(self)

    def _check_plant(self) -> None:
        """The plant with its uncertainty, and its motor limits (docs/robustness.md)."""
        plant = Plant(self.plant, self.uncertainty)
        if not isinstance(self.disturbances, Disturbances):
            raise ScenarioError(
                f"disturbances must be a Disturbances, got {type(self.disturbances).__name__}"
            )
        if not self.disturbances.is_zero and not plant.is_physical:
            raise ScenarioError(
                "disturbances need plant = 'physical': the paper plant has no motors, sensors "
                "or true arm of its own (docs/robustness.md)"
            )
        if not isinstance(self.limits, Limits) or not isinstance(self.arm, Arm):
            return  # reported by the checks below
        torque = self.limits.torque
        if torque and not plant.is_physical:
            raise ScenarioError(
                "limits.torque needs plant = 'physical': the paper plant has no motors"
            )
        actuated = len(self.arm.active)
        if torque and len(torque) != actuated:
            raise ScenarioError(
                f"limits.torque must have one limit per actuated joint ({actuated}), "
                f"got {len(torque)}"
            )

    @property
    def plant_spec(self) -> Plant:
        """The plant kind and its uncertainty as one :class:`~ua_env.scenarios.plant.Plant`
        (``plant_spec.is_physical`` is the test for the physical plant)."""
        return Plant(self.plant, self.uncertainty)

    def with_plant(self, plant: str | None = None, uncertainty: Any = None) -> Scenario:
        """This scenario with its plant kind and its ``[uncertainty]`` table replaced by
        ``plant`` and ``uncertainty`` (an Uncertainty or a table) where they are given;
        None keeps its own. Returns this very scenario when nothing changes."""
        spec = self.plant_spec.replaced(plant, uncertainty)
        changes = {
            name: value
            for name, value in (("plant", spec.kind), ("uncertainty", spec.uncertainty))
            if value != getattr(self, name)
        }
        return dataclasses.replace(self, **changes) if changes else self

    # Derived quantities -------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return self.arm.n_joints

    @property
    def n_pscs(self) -> int:
        """P, the number of PSCs a switching interval chooses from: C(n, m), one per set
        of m controlled joints (the actions of the env, the values of a gene)."""
        return math.comb(self.arm.n_joints, len(self.arm.active))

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
        """A plain dict (the TOML file's content) that :meth:`from_dict` reads back: one key
        per field, as the field's metadata writes it."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            key: _Key = f.metadata["key"]
            value = getattr(self, f.name)
            if key.omit_default and value == _default(f):
                continue
            out[f.name] = key.write(value)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "scenario") -> Scenario:
        """Build a scenario from the TOML table layout; unknown keys are errors."""
        fields = dataclasses.fields(cls)
        check_keys(source, data, [f.name for f in fields])
        for f in fields:
            if f.name not in data and f.metadata["key"].absent is MISSING and _required(f):
                raise ScenarioError(f"{source} is missing the required key {f.name!r}")
        arguments = {}
        for f in fields:
            key: _Key = f.metadata["key"]
            if f.name in data:
                arguments[f.name] = key.read(f.name, data[f.name], source)
            elif key.absent is not MISSING:
                arguments[f.name] = key.read(f.name, key.absent, source)
        return cls(**arguments)


def _required(f: dataclasses.Field) -> bool:
    return f.default is MISSING and f.default_factory is MISSING


def _default(f: dataclasses.Field) -> Any:
    return f.default_factory() if f.default is MISSING else f.default


def _whole_ratio(name: str, numerator: float, denominator: float) -> int:
    ratio = numerator / denominator
    whole = round(ratio)
    if whole < 1 or abs(ratio - whole) > 1e-9 * max(1.0, ratio):
        raise ScenarioError(f"{name} = {ratio:g} must be a positive whole number")
    return whole


def _table(key: str, value: Any) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ScenarioError(f"[{key}] must be a table, got {value!r}")
    return value


def _build(cls: type, section: str, data: Mapping[str, Any]) -> Any:
    names = [f.name for f in dataclasses.fields(cls)]
    check_keys(section, data, names)
    try:
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})
    except TypeError as exc:  # a required field is missing
        raise ScenarioError(f"{section}: {exc}") from None


def _obstacle_to_dict(obstacle: Obstacle) -> dict[str, Any]:
    out: dict[str, Any] = {"shape": SHAPE_NAMES[type(obstacle)]}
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
    if shape not in SHAPES:
        raise ScenarioError(f"{section}.shape must be one of {sorted(SHAPES)}, got {shape!r}")
    cls = SHAPES[shape]
    fields = {k: v for k, v in data.items() if k != "shape"}
    check_keys(section, fields, [f.name for f in dataclasses.fields(cls)])
    if "motion" in fields:
        fields["motion"] = _build(Motion, f"{section}.motion", _table("motion", fields["motion"]))
    if "vertices" in fields:
        fields["vertices"] = check_sequence(f"{section}.vertices", fields["vertices"])
    try:
        return cls(**fields)
    except TypeError as exc:
        raise ScenarioError(f"{section}: {exc}") from None
