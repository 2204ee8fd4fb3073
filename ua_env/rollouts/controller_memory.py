"""The digital controller's memory between two calls of an engine (docs/batch.md).

A digital controller with a measurement delay of D steps, or motors with a response
k != 1 (docs/robustness.md, "The digital controller"), remembers past steps: at step k it
commands from the measurement of step k - D and its motors start from u_{k-1}. The state
``[q, qdot]`` does not hold that, so an engine that plays a rollout in pieces,
:func:`ua_env.advance_states` one switching interval per call, hands it back and forth as a
:class:`ControllerMemory`: ``result.memory`` of one interval is the ``memory=`` of the next.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ControllerMemory", "check_memory", "empty_memory", "has_memory", "interval_memory"]


@dataclass(frozen=True)
class ControllerMemory:
    """What the digital controllers of B rows remember at the start of a step k (the first
    step of the next interval).

    Attributes:
        measurements: (B, D, 2n) float64, D the longest delay of the rows in steps:
            ``measurements[b, j]`` is the state ``[q, qdot]`` that row b's sensors measured
            at step k - 1 - j (x_{m,0} for a step before 0, which the controller sees while
            k < D). Row b reads only its own first D_b columns; the others hold 0.
        torques: (B, m) float64, u_{k-1}: each motor's last torque, after its response and
            saturation, before the torque noise.

    A row without sample-and-hold remembers nothing (its arrays hold 0). The memory at the
    start of a rollout (step 0) needs no arrays: the controller then sees x_{m,0} and
    u_{-1} = 0, which is what ``memory=None`` means at interval 0.
    """

    measurements: np.ndarray
    torques: np.ndarray

    def __len__(self) -> int:
        return int(self.torques.shape[0])

    def take(self, rows) -> ControllerMemory:
        """The memory of the given ``rows`` (indices or a bool mask, as numpy takes them)."""
        return ControllerMemory(
            np.ascontiguousarray(self.measurements[rows]), np.ascontiguousarray(self.torques[rows])
        )

    def fitted(self, delay_steps: int, fill) -> ControllerMemory:
        """The same memory with room for ``delay_steps`` (D') measurements: cut to the D'
        latest, or widened with copies of the last column (``fill``, a state (2n), for a
        memory that holds none). For a controller model whose delay differs from the one
        that kept the memory (docs/robustness.md, "Closed loop: mpc"); the last column is
        the oldest measurement of a row whose delay fills every column (one controller's
        memory), a 0 for a row of a shorter delay."""
        have = self.measurements.shape[1]
        if delay_steps <= have:
            return ControllerMemory(
                np.ascontiguousarray(self.measurements[:, :delay_steps]), self.torques
            )
        rows = len(self)
        oldest = self.measurements[:, -1] if have else np.broadcast_to(fill, (rows, len(fill)))
        extra = np.repeat(np.asarray(oldest)[:, None, :], delay_steps - have, axis=1)
        return ControllerMemory(np.concatenate([self.measurements, extra], axis=1), self.torques)


def empty_memory(rows: int, delay_steps: int, n2: int, m: int) -> ControllerMemory:
    """Zeros of the shapes a memory of ``rows`` rows has (the start memory's arrays)."""
    return ControllerMemory(np.zeros((rows, delay_steps, n2)), np.zeros((rows, m)))


def check_memory(memory, rows: int, delay_steps: int, n2: int, m: int) -> ControllerMemory:
    """``memory`` checked against ``rows`` rows of a batch whose longest delay is
    ``delay_steps`` (D): a :class:`ControllerMemory` of finite float64 arrays of shapes
    (rows, D' >= D, 2n) and (rows, m), else ``TypeError`` / ``ValueError`` (one line).
    Returned with its D columns: the rest, beyond every row's delay, are unused (the memory
    of a larger batch serves a subset of its rows, :meth:`ControllerMemory.take`)."""
    if not isinstance(memory, ControllerMemory):
        raise TypeError(
            f"memory must be the ControllerMemory of the interval before (IntervalResult."
            f"memory), got {type(memory).__name__}"
        )
    measurements = np.ascontiguousarray(memory.measurements, dtype=np.float64)
    torques = np.ascontiguousarray(memory.torques, dtype=np.float64)
    shape = measurements.shape
    if (len(shape) != 3 or shape[0] != rows or shape[1] < delay_steps or shape[2] != n2
            or torques.shape != (rows, m)):  # fmt: skip
        raise ValueError(
            f"memory must hold measurements of shape {(rows, delay_steps, n2)} (or more "
            f"columns) and torques of shape {(rows, m)}: one row per state, D = "
            f"{delay_steps} the longest delay; got {shape} and {torques.shape}"
        )
    measurements = np.ascontiguousarray(measurements[:, :delay_steps])
    if not (np.all(np.isfinite(measurements)) and np.all(np.isfinite(torques))):
        raise ValueError("memory is not finite")
    return ControllerMemory(measurements, torques)


def has_memory(models) -> np.ndarray:
    """Whether each row of a :class:`~ua_env.physics.model_batch.ModelBatch` (or a Model)
    runs a digital controller that remembers past steps: a delay or a torque response."""
    return np.asarray(models.sample_hold) & (
        (np.asarray(models.delay_steps) > 0) | (np.asarray(models.torque_response) != 1.0)
    )


def interval_memory(batch, memory, interval: int, states: int, pscs: int):
    """The controller memory that :func:`ua_env.advance_states` starts ``interval`` from
    on ``batch`` (a ModelBatch) for ``states`` states and ``pscs`` PSCs: one row per
    state, or one for all (repeated, as one state is for several PSCs), checked; None
    when no row remembers anything; the start memory at interval 0 for ``memory=None``,
    refused later."""
    if not has_memory(batch).any():
        return None
    n2, m = 2 * int(batch.n[0]), int(batch.m[0])
    delay = int(np.max(np.where(batch.sample_hold, batch.delay_steps, 0)))
    rows = max(states, pscs)
    if memory is None:
        if interval > 0:
            raise ValueError(
                f"advance_states needs memory= at interval {interval}: the digital "
                "controller's delay or torque response remembers past steps (pass the "
                "previous interval's IntervalResult.memory; docs/batch.md)"
            )
        return empty_memory(rows, delay, n2, m)
    if isinstance(memory, ControllerMemory) and len(memory) == 1 and rows > 1:
        memory = memory.take(np.zeros(rows, dtype=np.int64))
    return check_memory(memory, rows, delay, n2, m)
