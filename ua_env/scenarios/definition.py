"""The :class:`Scenario` dataclass: one planning problem, validated on construction, and its
table layout (:meth:`Scenario.to_dict` / :meth:`Scenario.from_dict`, the content of a TOML
file; reading and writing files is :mod:`ua_env.scenarios.toml_io`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from ua_env.scenarios.bounds import check_obstacle_count, check_scenario_bounds
from ua_env.scenarios.parts import (
    _SHAPE_NAMES,
    _SHAPES,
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
    _check_keys,
    _floats,
    _positive,
    _sequence,
)
from ua_env.scenarios.scene import check_scenario_geometry
from ua_env.scenarios.uncertainty import Uncertainty

__all__ = ["Scenario"]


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
        uncertainty: how far the true plant may differ from this nominal scenario, an
            :class:`~ua_env.scenarios.uncertainty.Uncertainty` (the ``[uncertainty]``
            table; docs/robustness.md). The default, all zero, is the nominal plant; a
            non-zero one needs ``plant = "physical"``. It is data for
            :func:`ua_env.sample_models` and :func:`ua_env.evaluate_robustness`: a plain
            rollout always runs the nominal plant.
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
    uncertainty: Uncertainty = field(default_factory=Uncertainty)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ScenarioError(f"name must be a non-empty string, got {self.name!r}")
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
        # --- the documented limits (steps, PSCs, obstacles, magnitudes): ua_env/scenarios/bounds.py
        check_scenario_bounds(self)  # before the geometry check, which is work per obstacle
        # ------------------------------------------------------------------------------------
        check_scenario_geometry(self)

    def _check_plant(self) -> None:
        """The plant and its motor limits (docs/robustness.md)."""
        if self.plant not in ("paper", "physical"):
            raise ScenarioError(f"plant must be 'paper' or 'physical', got {self.plant!r}")
        if not isinstance(self.limits, Limits) or not isinstance(self.arm, Arm):
            return  # reported by the checks below
        if not isinstance(self.uncertainty, Uncertainty):
            raise ScenarioError(
                f"uncertainty must be an Uncertainty, got {type(self.uncertainty).__name__}"
            )
        if not self.uncertainty.is_zero and self.plant != "physical":
            raise ScenarioError(
                "uncertainty needs plant = 'physical': the paper plant has no separate true arm "
                "or sensors"
            )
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
            # Written only where they differ from the defaults, so that the files (and the
            # digests of the leaderboard's results) of paper-plant scenarios stay as they were.
            "limits": {k: v for k, v in _lists(dataclasses.asdict(self.limits)).items() if v != []},
            **({"plant": self.plant} if self.plant != "paper" else {}),
            **({"uncertainty": u} if (u := self.uncertainty.to_dict()) else {}),
            "obstacles": [_obstacle_to_dict(o) for o in self.obstacles],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "scenario") -> Scenario:
        """Build a scenario from the TOML table layout; unknown keys are errors."""
        top = [
            "name", "description", "horizon", "time_step", "switch_interval", "start",
            "goal", "weights", "arm", "controller", "vsdm", "limits", "obstacles", "plant",
            "uncertainty",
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
        check_obstacle_count(len(raw_obstacles), f"{source} obstacles")  # before building them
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
            uncertainty=Uncertainty.from_dict(data.get("uncertainty", {})),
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
