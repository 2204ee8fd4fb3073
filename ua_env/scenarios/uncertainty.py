"""The ``[uncertainty]`` table of a scenario: how far the true arm and its sensors may differ
from the nominal model (docs/robustness.md, "Uncertainty as data").

An :class:`Uncertainty` is plain data; :func:`ua_env.sample_models` turns it into sampled
true plants. The distributions:

* ``masses``, ``lengths``, ``com``, ``inertias``: relative half-widths r in [0, 1). Each
  link's quantity is the nominal one times a factor drawn uniformly from [1 - r, 1 + r],
  one independent draw per link and per quantity (a centre of mass is then clipped onto its
  true link, [0, l_i]);
* ``friction``: ``[low, high]`` [N m s/rad], each joint's viscous friction coefficient
  drawn uniformly from it (empty: none);
* ``q_noise``, ``qd_noise`` [rad, rad/s]: standard deviations of the Gaussian measurement
  noise on every angle and rate, drawn per RK4 step;
* ``torque_noise`` [N m]: standard deviation of the Gaussian error on every motor's torque;
* ``obstacle_position`` [m]: standard deviation of each true obstacle's offset from the one
  the controller knows, Gaussian, independent per obstacle and axis, fixed over the
  rollout. The VSDM and the observations use the known obstacles; collisions and the
  clearance are judged against the true ones.

The digital controller's ranges (docs/robustness.md, "The digital controller"), each
``[low, high]`` drawn uniformly per plant (empty: the scenario's ``[disturbances]`` value):

* ``delay`` [s]: the measurement delay, drawn uniformly from the whole time steps in the
  range;
* ``torque_response``: the motors' response factor k, within (0, 2];
* ``coulomb`` [N m]: each joint's Coulomb friction, one draw per joint;
* ``pulse_amplitude`` [N m] and ``pulse_width`` [s] (low > 0): the torque pulses' peak
  and width, one draw each per plant; their number is the scenario's ``pulse_count`` (a
  batch's plants share the shape of their pulse table), their times and signs come from
  the plant's own noise seed.

A drawn delay or torque response turns the scenario's ``sample_hold`` on. Every check
raises :class:`~ua_env.scenarios.parts.ScenarioError` naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from ua_env.scenarios.parts import ScenarioError, read_table

__all__ = [
    "MAX_OBSTACLE_OFFSET",
    "NOISE_FIELDS",
    "RANGE_FIELDS",
    "RELATIVE_FIELDS",
    "Uncertainty",
]

#: The relative ranges of the arm's parameters, in the order they are drawn.
RELATIVE_FIELDS = ("masses", "lengths", "com", "inertias")
#: The standard deviations of the noise.
NOISE_FIELDS = ("q_noise", "qd_noise", "torque_noise", "obstacle_position")

#: The largest ``obstacle_position`` standard deviation [m]: far beyond any arm's reach, and
#: far below the offsets (about 1e15 m) at which the compiled distance code breaks down.
MAX_OBSTACLE_OFFSET = 1e6

#: The ``[low, high]`` ranges, each empty (none) or two numbers with low <= high.
RANGE_FIELDS = ("friction", "delay", "torque_response", "coulomb", "pulse_amplitude",
                "pulse_width")  # fmt: skip


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f"uncertainty.{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ScenarioError(f"uncertainty.{name} must be finite, got {value!r}")
    if v < 0.0:
        raise ScenarioError(f"uncertainty.{name} must be >= 0, got {value!r}")
    return v


def _range(name: str, value: Any) -> tuple[float, ...]:
    """A ``[low, high]`` range (or empty), checked: numbers >= 0 with low <= high."""
    if isinstance(value, str | bytes) or not isinstance(value, list | tuple):
        raise ScenarioError(
            f"uncertainty.{name} must be a range [low, high] (or empty), got {value!r}"
        )
    if not value:
        return ()
    if len(value) != 2:
        raise ScenarioError(f"uncertainty.{name} must be a range [low, high], got {list(value)}")
    low = _number(f"{name}[0]", value[0])
    high = _number(f"{name}[1]", value[1])
    if low > high:
        raise ScenarioError(f"uncertainty.{name} = [{low}, {high}] has low > high")
    return (low, high)


@dataclass(frozen=True)
class Uncertainty:
    """How the true plant may differ from the nominal scenario (see the module docstring).

    All zero (the default) is the nominal plant: no model error and no noise.
    """

    masses: float = 0.0
    lengths: float = 0.0
    com: float = 0.0
    inertias: float = 0.0
    friction: tuple[float, ...] = ()
    q_noise: float = 0.0
    qd_noise: float = 0.0
    torque_noise: float = 0.0
    obstacle_position: float = 0.0
    delay: tuple[float, ...] = ()
    torque_response: tuple[float, ...] = ()
    coulomb: tuple[float, ...] = ()
    pulse_amplitude: tuple[float, ...] = ()
    pulse_width: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for name in RELATIVE_FIELDS:
            r = _number(name, getattr(self, name))
            if r >= 1.0:
                raise ScenarioError(
                    f"uncertainty.{name} = {r} is a relative range and must be below 1 (100 %): "
                    "a factor 1 - r <= 0 is not a physical arm"
                )
            object.__setattr__(self, name, r)
        for name in NOISE_FIELDS:
            object.__setattr__(self, name, _number(name, getattr(self, name)))
        if self.obstacle_position > MAX_OBSTACLE_OFFSET:
            raise ScenarioError(
                f"uncertainty.obstacle_position = {self.obstacle_position:g} m; at most "
                f"{MAX_OBSTACLE_OFFSET:g} m is allowed (an obstacle that far off misses any arm)"
            )
        for name in RANGE_FIELDS:
            object.__setattr__(self, name, _range(name, getattr(self, name)))
        k = self.torque_response
        if k and not (k[0] > 0.0 and k[1] <= 2.0):
            raise ScenarioError(f"uncertainty.torque_response = {list(k)} must lie within (0, 2]")
        if self.pulse_width and not self.pulse_width[0] > 0.0:
            raise ScenarioError(
                f"uncertainty.pulse_width = {list(self.pulse_width)} must be above 0 s (a "
                "pulse of no width is no pulse)"
            )

    @property
    def is_zero(self) -> bool:
        """True for the nominal plant: no parameter range, no friction, no noise."""
        # A zero friction, Coulomb or pulse amplitude range adds nothing; a delay range,
        # even [0, 0], turns the digital controller on, and a pulse width range changes
        # the scenario's pulses.
        zero = Uncertainty(friction=self.friction, coulomb=self.coulomb,
                           pulse_amplitude=self.pulse_amplitude)  # fmt: skip
        return self == zero and not any(self.friction + self.coulomb + self.pulse_amplitude)

    def scaled(self, factor: float) -> Uncertainty:
        """Every range and standard deviation times ``factor`` (for sweeps over a level);
        the torque response, a factor itself, and the pulses' width are kept."""
        factor = _number("scale factor", factor)
        return Uncertainty(
            **{name: getattr(self, name) * factor for name in RELATIVE_FIELDS + NOISE_FIELDS},
            **{name: tuple(c * factor for c in getattr(self, name))
               for name in ("friction", "delay", "coulomb", "pulse_amplitude")},
            torque_response=self.torque_response, pulse_width=self.pulse_width,
        )  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        """The non-zero entries, as the ``[uncertainty]`` table holds them."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in RANGE_FIELDS:
                if value:
                    out[f.name] = list(value)
            elif value:
                out[f.name] = value
        return out

    @classmethod
    def from_dict(cls, data: Any, *, section: str = "[uncertainty]") -> Uncertainty:
        """Read the ``[uncertainty]`` table; unknown keys and wrong types are errors."""
        table = read_table(cls, data, section)
        return table if isinstance(table, Uncertainty) else cls(**table)
