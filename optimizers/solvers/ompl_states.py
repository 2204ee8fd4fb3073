"""What OMPL's planners plan in, for :mod:`optimizers.solvers.ompl_planners`: the real vector
that encodes an arm's state and its interval index (:class:`StateCodec`, scaled by powers of
two so that the round trip is exact), and a planned path as PSC choices (:class:`PlannedPath`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ua_env.scenarios.scenario import Scenario

__all__ = ["PlannedPath", "StateCodec"]


@dataclass(frozen=True)
class StateCodec:
    """The arm's state and interval index <-> the real vector OMPL plans in.

    OMPL measures distances (nearest neighbours, KPIECE's and EST's grids) in plain
    Euclidean terms, so the coordinates are scaled to comparable ranges: each is multiplied
    by a power of two, ``2**-e``, with ``e`` the least integer for which the coordinate's
    range fits in ``[-1, 1]``. A power of two scales exactly in floating point, so a decoded
    state is the very state the compiled step produced, bit for bit, and a planned path
    replays with :func:`ua_env.simulate` to the same numbers. The ranges: angles within
    ``limits.max_angle_error`` of the start and goal angles, rates within
    ``limits.max_speed`` (beyond either a rollout diverges, for a set-point nominal), the
    interval index in ``0 .. K``. The ranges are also the box random states are sampled
    from; a state outside it is still valid.

    Attributes:
        scale: (2n + 1,) the power of two each coordinate is multiplied by.
        low, high: (2n + 1,) the box, in OMPL's (scaled) coordinates.
        n_intervals: K.
    """

    scale: np.ndarray
    low: np.ndarray
    high: np.ndarray
    n_intervals: int

    @classmethod
    def for_scenario(cls, scenario: Scenario) -> StateCodec:
        n = scenario.arm.n_joints
        start, goal = np.asarray(scenario.start[:n]), np.asarray(scenario.goal[:n])
        angle, speed = scenario.limits.max_angle_error, scenario.limits.max_speed
        low = np.concatenate([np.minimum(start, goal) - angle, np.full(n, -speed), [0.0]])
        high = np.concatenate(
            [np.maximum(start, goal) + angle, np.full(n, speed), [scenario.n_intervals]]
        )
        reach = np.maximum(np.abs(low), np.abs(high))
        exponents = np.ceil(np.log2(np.where(reach > 0, reach, 1.0))).astype(int)
        scale = np.ldexp(1.0, -exponents)
        return cls(scale, low * scale, high * scale, scenario.n_intervals)

    @property
    def dimension(self) -> int:
        return int(self.scale.shape[0])

    def encode(self, state, interval: int) -> tuple[float, ...]:
        """OMPL's coordinates of ``state`` (2n) at the start of interval ``interval``."""
        return tuple(float(v) for v in np.append(state, interval) * self.scale)

    def decode_state(self, values) -> np.ndarray:
        """The arm's state (2n,) from OMPL's coordinates (the index left out)."""
        return np.asarray(values[:-1], dtype=np.float64) / self.scale[:-1]

    def decode_interval(self, value: float) -> int:
        """The interval index from its OMPL coordinate (-1 for a failed state)."""
        return -1 if value < 0 else round(value / self.scale[-1])


@dataclass(frozen=True)
class PlannedPath:
    """What one planning run returned.

    Attributes:
        pscs: the PSC of each interval of the planner's path: K of them if ``exact``, else
            the prefix of OMPL's approximate solution (the path that got furthest).
        energy: eq. (21) over those intervals, summed from the planner's own propagations.
        exact: whether the path plays all K intervals.
        propagations: interval propagations the run spent.
    """

    pscs: tuple[int, ...]
    energy: float
    exact: bool
    propagations: int

    def sequence(self, n_intervals: int) -> np.ndarray:
        """The whole sequence: the path, its last PSC held to the end (PSC 0 for a path that
        left the start nowhere)."""
        held = self.pscs[-1] if self.pscs else 0
        return np.array(self.pscs + (held,) * (n_intervals - len(self.pscs)), dtype=np.int64)
