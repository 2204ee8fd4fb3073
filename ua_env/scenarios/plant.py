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

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ua_env.scenarios.parts import ScenarioError
from ua_env.scenarios.uncertainty import Uncertainty

__all__ = ["PLANT_KINDS", "Disturbances", "Plant", "draw_disturbances"]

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

    Noise is drawn once per RK4 step and held over its four stages (the controller samples
    its sensors once per step). All zero (the default) means no noise at all: the seed is
    then never read and the results equal those without disturbances bit for bit.
    """

    friction: tuple[float, ...] = ()
    q_noise: float = 0.0
    qd_noise: float = 0.0
    torque_noise: float = 0.0
    seed: int = 0
    obstacle_offsets: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        offsets = tuple((float(dx), float(dy)) for dx, dy in self.obstacle_offsets)
        for i, (dx, dy) in enumerate(offsets):
            if not (math.isfinite(dx) and math.isfinite(dy)):
                raise ValueError(f"disturbances.obstacle_offsets[{i}] must be finite")
        object.__setattr__(self, "obstacle_offsets", offsets)
        friction = tuple(float(c) for c in self.friction)
        for i, c in enumerate(friction):
            if not (math.isfinite(c) and c >= 0.0):
                raise ValueError(f"disturbances.friction[{i}] must be >= 0 and finite, got {c}")
        object.__setattr__(self, "friction", friction)
        for name in ("q_noise", "qd_noise", "torque_noise"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"disturbances.{name} must be >= 0 and finite, got {value}")
            object.__setattr__(self, name, value)
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
            raise TypeError(f"disturbances.seed must be an integer, got {seed!r}")
        if not 0 <= int(seed) < 2**63:
            raise ValueError(f"disturbances.seed must lie in [0, 2**63), got {seed}")
        object.__setattr__(self, "seed", int(seed))

    @property
    def is_zero(self) -> bool:
        """True if nothing is added: no friction, no noise, no obstacle offset."""
        offset = any(dx or dy for dx, dy in self.obstacle_offsets)
        return not any(self.friction) and not (
            self.q_noise or self.qd_noise or self.torque_noise or offset
        )

    def model_fields(self, n_joints: int, n_obstacles: int) -> dict[str, Any]:
        """These disturbances as the fields of a compiled model of an arm of ``n_joints``
        among ``n_obstacles`` obstacles, by name (``ValueError`` on a length mismatch)."""
        friction = self.friction or (0.0,) * n_joints
        if len(friction) != n_joints:
            raise ValueError(
                f"disturbances.friction has {len(friction)} entries for a {n_joints}-joint arm"
            )
        offsets = self.obstacle_offsets or ((0.0, 0.0),) * n_obstacles
        if len(offsets) != n_obstacles:
            raise ValueError(
                f"disturbances.obstacle_offsets has {len(offsets)} entries for {n_obstacles} "
                "obstacles"
            )
        return {
            "friction": np.asarray(friction, dtype=np.float64),
            "q_noise": self.q_noise,
            "qd_noise": self.qd_noise,
            "torque_noise": self.torque_noise,
            "noise_seed": self.seed,
            "plant_obstacle_offset": np.asarray(offsets, dtype=np.float64).reshape(
                n_obstacles, 2
            ),
        }


def draw_disturbances(
    u: Uncertainty, rng: np.random.Generator, n_joints: int, n_obstacles: int
) -> Disturbances:
    """One true plant's disturbances within the ranges ``u``, drawn from ``rng``.

    It takes the same numbers in the same order whatever the ranges are (n uniforms for
    the friction, one 63-bit noise seed, 2 O standard normals for the obstacle offsets):
    draws at two levels of uncertainty are the same plants scaled. A new effect draws its
    numbers after these, so that every earlier number of a draw stays as it was.
    """
    friction_unit = rng.uniform(0.0, 1.0, size=n_joints)
    noise_seed = int(rng.integers(0, 2**63))
    offset_unit = rng.standard_normal(size=(n_obstacles, 2))
    if u.friction:
        low, high = u.friction
        friction = tuple(float(low + (high - low) * f) for f in friction_unit)
    else:
        friction = ()
    return Disturbances(
        friction=friction,
        q_noise=u.q_noise,
        qd_noise=u.qd_noise,
        torque_noise=u.torque_noise,
        seed=noise_seed,
        obstacle_offsets=tuple(
            (float(dx), float(dy)) for dx, dy in u.obstacle_position * offset_unit
        )
        if u.obstacle_position
        else (),
    )
