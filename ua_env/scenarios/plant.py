"""The plant: how the arm executes the controller, and what acts on it (docs/robustness.md).

Three steps, each written once here:

* the *range*: :class:`Plant`, a scenario's plant kind (``"paper"`` or ``"physical"``) with
  its :class:`~ua_env.scenarios.uncertainty.Uncertainty`, checked together;
* the *draw*: :func:`draw_disturbances` turns the ranges and a generator into one
  :class:`Disturbances` record (what acts on one true plant beyond its rigid-body arm);
* the *arrays*: :meth:`Disturbances.model_fields`, the compiled model's fields of it
  (:func:`ua_env.physics.model.compile_model` takes them as they are).

A new plant effect (an actuator delay, a torque response) is a range in
:class:`~ua_env.scenarios.uncertainty.Uncertainty`, a field of :class:`Disturbances` with
its draw and its arrays here, a field of :class:`~ua_env.physics.model.Model` and the
compiled code that reads it (:mod:`ua_env.physics.plant`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from ua_env.scenarios.parts import ScenarioError, read_table
from ua_env.scenarios.uncertainty import Uncertainty

__all__ = [
    "MAX_TORQUE_RESPONSE",
    "PLANT_KINDS",
    "Disturbances",
    "Plant",
    "delay_steps",
    "draw_disturbances",
    "max_delay_steps",
]

#: The plant kinds a scenario may name (``Scenario.plant``): the paper's eq. (16), or motors.
PLANT_KINDS = ("paper", "physical")


@dataclass(frozen=True)
class Plant:
    """A plant kind and how far the true plant may differ from the nominal scenario.

    Attributes:
        kind: ``"paper"`` (the paper's eq. (16): the virtual force acts on every joint, the
            passive ones included) or ``"physical"`` (motors deliver the controller's
            actuated torques; nothing acts on a passive joint).
        uncertainty: the ranges of the true plant. A non-zero one needs the physical
            plant: the paper plant has no separate true arm or sensors.

    Raises :class:`~ua_env.scenarios.parts.ScenarioError` (a ``ValueError``) naming the field.
    """

    kind: str = "paper"
    uncertainty: Uncertainty = field(default_factory=Uncertainty)

    def __post_init__(self) -> None:
        if self.kind not in PLANT_KINDS:
            raise ScenarioError(f"plant must be 'paper' or 'physical', got {self.kind!r}")
        if not isinstance(self.uncertainty, Uncertainty):
            raise ScenarioError(
                f"uncertainty must be an Uncertainty, got {type(self.uncertainty).__name__}"
            )
        if not self.uncertainty.is_zero and not self.is_physical:
            raise ScenarioError(
                "uncertainty needs plant = 'physical': this scenario runs the paper plant, "
                "which has no separate true arm or sensors (docs/robustness.md)"
            )

    @property
    def is_physical(self) -> bool:
        """True for the physical plant: motors, a true arm of its own, sensors."""
        return self.kind == "physical"

    def replaced(self, kind: str | None = None, uncertainty: Any = None) -> Plant:
        """This plant with ``kind`` and ``uncertainty`` (an Uncertainty or an
        ``[uncertainty]`` table) where they are given; None keeps this one's."""
        return Plant(
            self.kind if kind is None else kind,
            self.uncertainty if uncertainty is None else Uncertainty.from_dict(uncertainty),
        )


#: The largest motor response factor k: beyond 2 the first-order response is unstable.
MAX_TORQUE_RESPONSE = 2.0


def delay_steps(delay: float, time_step: float) -> int:
    """The whole number of time steps of a measurement ``delay`` [s]; ``ScenarioError``
    naming the field for a delay that is not one (to 1e-9 s)."""
    steps = round(delay / time_step)
    if abs(steps * time_step - delay) > 1e-9:
        raise ScenarioError(
            f"disturbances.delay = {delay:g} s is not a whole number of time steps "
            f"(time_step = {time_step:g} s)"
        )
    return int(steps)


def max_delay_steps(scenario) -> int:
    """The longest delay in steps of ``scenario`` (its ``[disturbances]``) or of any true
    plant drawn from its ``[uncertainty]``: how much memory an engine keeps per episode."""
    steps = delay_steps(scenario.disturbances.delay, scenario.time_step)
    drawn = scenario.uncertainty.delay
    if drawn:
        steps = max(steps, math.floor(drawn[1] / scenario.time_step + 1e-9))
    return steps


def _check_count(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise ScenarioError(f"disturbances.{name} must be an integer >= 0, got {value!r}")
    return int(value)


def _check_per_joint(name: str, values: Any) -> tuple[float, ...]:
    if isinstance(values, str | bytes) or not isinstance(values, list | tuple):
        raise ScenarioError(f"disturbances.{name} must be one number per joint, got {values!r}")
    out = []
    for i, c in enumerate(values):
        if isinstance(c, bool) or not isinstance(c, int | float) or not (
            math.isfinite(c) and c >= 0.0
        ):
            raise ScenarioError(f"disturbances.{name}[{i}] must be >= 0 and finite, got {c!r}")
        out.append(float(c))
    return tuple(out)


@dataclass(frozen=True)
class Disturbances:
    """What acts on one true physical plant beyond its rigid-body dynamics.

    Attributes:
        friction: viscous friction coefficient c_i of every joint [N m s/rad], each >= 0;
            empty (the default) means none. The plant's joint i feels -c_i qdot_i.
        q_noise: standard deviation of the Gaussian noise on the measured angles [rad].
        qd_noise: standard deviation of the noise on the measured rates [rad/s].
        torque_noise: standard deviation of the Gaussian error added to every motor's
            torque [N m].
        seed: the noise stream's seed, an integer in [0, 2**63). The draws are a hash of
            (seed, step, channel), so they do not depend on threads or batch order.
        obstacle_offsets: one (dx, dy) [m] per obstacle of the scenario, or empty (none):
            the true obstacle lies there relative to the one the controller knows. The
            VSDM and the observation use the known obstacles, the collision check and
            the clearance the true ones.
        sample_hold: the digital controller (docs/robustness.md, "The digital controller"):
            the controller runs once per time step, at its start, and its motor torques are
            held over the step's four RK4 stages. False (the default): it is evaluated at
            every stage.
        delay: the measurement delay [s], a whole number of time steps (needs
            ``sample_hold``): the controller of step k sees the measured state of step
            k - delay / h (of step 0 before that).
        torque_response: the motors' response factor k, 0 < k <= 2 (needs ``sample_hold``
            unless 1): they deliver u_k = u_{k-1} + k (u_cmd,k - u_{k-1}), u_{-1} = 0, then
            saturated. 1 (the default) delivers the command.
        coulomb: Coulomb friction tau_c,i of every joint [N m], each >= 0, empty (the
            default) none: joint i feels -tau_c,i sign(qdot_i), the exact sign (0 at rest).
        pulse_count: Gaussian torque pulses per joint over the horizon (passive joints
            included), at times drawn uniformly from [0, T) by the noise stream.
        pulse_amplitude: each pulse's peak torque [N m], its sign drawn (+ or -).
        pulse_width: each pulse's standard deviation in time [s] (> 0 if there are pulses).

    Noise is drawn once per RK4 step and held over its four stages (the controller samples
    its sensors once per step). All zero (the default) means no noise at all: the seed is
    then never read and the results equal those without disturbances bit for bit.
    Bad values raise :class:`~ua_env.scenarios.parts.ScenarioError` (a ``ValueError``)
    naming the field.
    """

    friction: tuple[float, ...] = ()
    q_noise: float = 0.0
    qd_noise: float = 0.0
    torque_noise: float = 0.0
    seed: int = 0
    obstacle_offsets: tuple[tuple[float, float], ...] = ()
    sample_hold: bool = False
    delay: float = 0.0
    torque_response: float = 1.0
    coulomb: tuple[float, ...] = ()
    pulse_count: int = 0
    pulse_amplitude: float = 0.0
    pulse_width: float = 0.0

    def __post_init__(self) -> None:
        offsets = tuple((float(dx), float(dy)) for dx, dy in self.obstacle_offsets)
        for i, (dx, dy) in enumerate(offsets):
            if not (math.isfinite(dx) and math.isfinite(dy)):
                raise ValueError(f"disturbances.obstacle_offsets[{i}] must be finite")
        object.__setattr__(self, "obstacle_offsets", offsets)
        object.__setattr__(self, "friction", _check_per_joint("friction", self.friction))
        object.__setattr__(self, "coulomb", _check_per_joint("coulomb", self.coulomb))
        for name in ("q_noise", "qd_noise", "torque_noise", "delay", "pulse_amplitude",
                     "pulse_width"):  # fmt: skip
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating) or not (
                math.isfinite(value) and value >= 0.0
            ):
                raise ScenarioError(f"disturbances.{name} must be >= 0 and finite, got {value!r}")
            object.__setattr__(self, name, float(value))
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
            raise TypeError(f"disturbances.seed must be an integer, got {seed!r}")
        if not 0 <= int(seed) < 2**63:
            raise ValueError(f"disturbances.seed must lie in [0, 2**63), got {seed}")
        object.__setattr__(self, "seed", int(seed))
        self._check_digital()

    def _check_digital(self) -> None:
        if not isinstance(self.sample_hold, bool | np.bool_):
            raise ScenarioError(
                f"disturbances.sample_hold must be true or false, got {self.sample_hold!r}"
            )
        object.__setattr__(self, "sample_hold", bool(self.sample_hold))
        k = self.torque_response
        if isinstance(k, bool) or not isinstance(k, int | float | np.floating) or not (
            0.0 < k <= MAX_TORQUE_RESPONSE
        ):
            raise ScenarioError(
                f"disturbances.torque_response must lie in (0, {MAX_TORQUE_RESPONSE:g}], got {k!r}"
            )
        object.__setattr__(self, "torque_response", float(k))
        for name, off in (("delay", self.delay == 0.0), ("torque_response", k == 1.0)):
            if not off and not self.sample_hold:
                raise ScenarioError(
                    f"disturbances.{name} needs sample_hold = true: it acts on the digital "
                    "controller's steps (docs/robustness.md)"
                )
        object.__setattr__(self, "pulse_count", _check_count("pulse_count", self.pulse_count))
        if self.pulse_count and self.pulse_amplitude and not self.pulse_width > 0.0:
            raise ScenarioError(
                "disturbances.pulse_width must be > 0 when there are pulses (pulse_count and "
                "pulse_amplitude > 0)"
            )

    @property
    def has_pulses(self) -> bool:
        """True if torque pulses act (a count and an amplitude)."""
        return bool(self.pulse_count and self.pulse_amplitude)

    @property
    def is_zero(self) -> bool:
        """True if nothing is added: no friction, no noise, no obstacle offset, no digital
        controller, no pulses."""
        offset = any(dx or dy for dx, dy in self.obstacle_offsets)
        return not any(self.friction) and not any(self.coulomb) and not (
            self.q_noise or self.qd_noise or self.torque_noise or offset or self.sample_hold
            or self.has_pulses
        )

    def to_dict(self) -> dict[str, Any]:
        """The entries that differ from the defaults, as the ``[disturbances]`` table holds
        them (tuples as lists)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if value != f.default and not (f.name in _TUPLE_FIELDS and not value):
                out[f.name] = [list(v) for v in value] if f.name == "obstacle_offsets" else (
                    list(value) if isinstance(value, tuple) else value
                )
        return out

    @classmethod
    def from_dict(cls, data: Any, *, section: str = "[disturbances]") -> Disturbances:
        """Read the ``[disturbances]`` table; unknown keys and wrong types are errors."""
        table = read_table(cls, data, section)
        if isinstance(table, Disturbances):
            return table
        for name in _TUPLE_FIELDS:
            if name in table and not isinstance(table[name], tuple):
                raise ScenarioError(f"disturbances.{name} must be an array, got {table[name]!r}")
        try:
            return cls(**table)
        except (TypeError, ValueError) as error:
            if isinstance(error, ScenarioError):
                raise
            raise ScenarioError(str(error)) from None

    def check_for(self, n_joints: int, n_obstacles: int, time_step: float) -> None:
        """Check these disturbances against a scenario's arm of ``n_joints``, its
        ``n_obstacles`` and its ``time_step``: per-joint and per-obstacle lengths, a delay
        on the time grid (``ScenarioError`` naming the field)."""
        for name in ("friction", "coulomb"):
            values = getattr(self, name)
            if values and len(values) != n_joints:
                raise ScenarioError(
                    f"disturbances.{name} has {len(values)} entries for a {n_joints}-joint arm"
                )
        offsets = self.obstacle_offsets
        if offsets and len(offsets) != n_obstacles:
            raise ScenarioError(
                f"disturbances.obstacle_offsets has {len(offsets)} entries for {n_obstacles} "
                "obstacles"
            )
        delay_steps(self.delay, time_step)

    def model_fields(
        self, n_joints: int, n_obstacles: int, time_step: float = 0.01
    ) -> dict[str, Any]:
        """These disturbances as the fields of a compiled model of an arm of ``n_joints``
        among ``n_obstacles`` obstacles on a grid of ``time_step``, by name (``ValueError``
        on a length mismatch or a delay off the grid). The pulses' fields are not among
        them: the physics core draws them from the noise stream
        (:func:`ua_env.physics.noise_stream.pulse_fields`)."""
        self.check_for(n_joints, n_obstacles, time_step)
        friction = self.friction or (0.0,) * n_joints
        coulomb = self.coulomb or (0.0,) * n_joints
        offsets = self.obstacle_offsets or ((0.0, 0.0),) * n_obstacles
        return {
            "friction": np.asarray(friction, dtype=np.float64),
            "q_noise": self.q_noise,
            "qd_noise": self.qd_noise,
            "torque_noise": self.torque_noise,
            "noise_seed": self.seed,
            "plant_obstacle_offset": np.asarray(offsets, dtype=np.float64).reshape(
                n_obstacles, 2
            ),
            "sample_hold": self.sample_hold,
            "delay_steps": delay_steps(self.delay, time_step),
            "torque_response": self.torque_response,
            "coulomb": np.asarray(coulomb, dtype=np.float64),
        }


#: The fields of Disturbances that are sequences (arrays in a TOML table).
_TUPLE_FIELDS = ("friction", "obstacle_offsets", "coulomb")


def draw_disturbances(
    u: Uncertainty,
    rng: np.random.Generator,
    n_joints: int,
    n_obstacles: int,
    *,
    base: Disturbances | None = None,
    time_step: float = 0.01,
) -> Disturbances:
    """One true plant's disturbances within the ranges ``u``, drawn from ``rng``.

    ``base`` (the scenario's ``[disturbances]`` table; default none) gives every field that
    ``u`` has no range for; a drawn delay or torque response also turns ``sample_hold`` on.
    A drawn delay is a whole number of ``time_step`` s, uniform over the whole steps in the
    range.

    It takes the same numbers in the same order whatever the ranges are (n uniforms for
    the friction, one 63-bit noise seed, 2 O standard normals for the obstacle offsets,
    then one uniform for the delay, one for the torque response, n for the Coulomb
    friction and two for the pulses' amplitude and width): draws at two levels of
    uncertainty are the same plants scaled. A new effect
    draws its numbers after these, so that every earlier number of a draw stays as it was.
    """
    base = Disturbances() if base is None else base
    friction_unit = rng.uniform(0.0, 1.0, size=n_joints)
    noise_seed = int(rng.integers(0, 2**63))
    offset_unit = rng.standard_normal(size=(n_obstacles, 2))
    delay_unit, response_unit = rng.uniform(0.0, 1.0, size=2)
    coulomb_unit = rng.uniform(0.0, 1.0, size=n_joints)
    pulse_unit = rng.uniform(0.0, 1.0, size=2)  # amplitude, width
    fields_ = {
        "friction": _in_range(u.friction, friction_unit) if u.friction else base.friction,
        "q_noise": u.q_noise or base.q_noise,
        "qd_noise": u.qd_noise or base.qd_noise,
        "torque_noise": u.torque_noise or base.torque_noise,
        "seed": noise_seed,
        "obstacle_offsets": tuple(
            (float(dx), float(dy)) for dx, dy in u.obstacle_position * offset_unit
        )
        if u.obstacle_position
        else base.obstacle_offsets,
        "coulomb": _in_range(u.coulomb, coulomb_unit) if u.coulomb else base.coulomb,
    }
    if u.delay:
        fields_["delay"] = _whole_steps(u.delay, delay_unit, time_step)
    if u.torque_response:
        fields_["torque_response"] = _in_range(u.torque_response, [response_unit])[0]
    if u.pulse_amplitude:
        fields_["pulse_amplitude"] = _in_range(u.pulse_amplitude, pulse_unit[:1])[0]
    if u.pulse_width:
        fields_["pulse_width"] = _in_range(u.pulse_width, pulse_unit[1:2])[0]
    fields_["sample_hold"] = base.sample_hold or bool(u.delay or u.torque_response)
    return dataclasses.replace(base, **fields_)


def check_draws(u: Uncertainty, base: Disturbances, time_step: float) -> None:
    """Refuse, when the scenario loads, the ranges that :func:`draw_disturbances` would fail
    on for some draw: a delay range holding no whole time step, and drawn pulse amplitudes
    on pulses of no width (``base.pulse_width`` 0 and no ``pulse_width`` range)."""
    if u.delay:
        _whole_steps(u.delay, 0.0, time_step)
    if u.pulse_amplitude and u.pulse_amplitude[1] > 0.0 and base.pulse_count:
        if not u.pulse_width and not base.pulse_width > 0.0:
            raise ScenarioError(
                f"uncertainty.pulse_amplitude = {list(u.pulse_amplitude)} draws pulses, but "
                "disturbances.pulse_width is 0 and [uncertainty] has no pulse_width range: "
                "give the pulses a width"
            )


def _in_range(bounds: tuple[float, float], units) -> tuple[float, ...]:
    low, high = bounds
    return tuple(float(low + (high - low) * f) for f in units)


def _whole_steps(bounds: tuple[float, float], unit: float, time_step: float) -> float:
    """A delay [s] drawn uniformly from the whole steps within ``bounds`` [s]."""
    first = math.ceil(bounds[0] / time_step - 1e-9)
    last = math.floor(bounds[1] / time_step + 1e-9)
    if first > last:
        raise ScenarioError(
            f"uncertainty.delay = {list(bounds)} s holds no whole time step "
            f"(time_step = {time_step:g} s)"
        )
    return min(first + math.floor(unit * (last - first + 1)), last) * time_step
