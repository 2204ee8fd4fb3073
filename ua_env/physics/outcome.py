"""How a rollout ends, and the penalised score that ranks every rollout (docs/outcomes.md).

A rollout ends in exactly one :class:`Outcome`. Its cost ``energy`` is eq. (21) summed over
the steps it ran. Its **score**, the number every solver minimises and the env's return
negates, is

* ``energy`` for a completed rollout, and
* ``(2 N - k + 1) * C + energy / max(k, 1)`` for a failed one that ran k of its N steps,

where ``C = sum_i W_i max_angle_error^2 + sum_i W_{n+i} max_speed^2`` bounds e^T W e at any
state that has not diverged (``Model.step_cost_bound``). Every step a failed rollout did
not run is charged at C (docs/outcomes.md, "The score"), and its energy
enters as its mean cost per step run, which also lies in [0, C]. So:

* every failure scores at least ``(N + 1) C``, more than the ``N C`` a completed rollout
  can cost at most: any completed collision-free rollout ranks above any failure;
* of any two failed rollouts, the one that failed earlier scores at least as much: k1 < k2
  steps leave at least one more C to pay, and the mean-cost terms differ by at most C.
  Failures rank by how long they ran, then by their mean cost: failing early never pays.
  (With a flat penalty a learner learns to crash at once; see docs/outcomes.md, "Why not
  a flat penalty".)
* every score stays below ``(2 N + 2) C`` (about 3.9e9 on the paper scenario).

Why the mean and not the energy itself: ``energy + (N - k) * C`` orders two failures only
when they share their first steps (a test found random sequences failing at steps 312 and
313 of the paper scenario scored the wrong way round), and charging each missing step at
``N C`` instead, which does order them, makes early failures score about 1e12, swamping
every difference between completed rollouts in a learner's value estimates.

``score = energy + failure_penalty(energy, k, N, C)``: the env pays
:func:`failure_penalty` as an extra negative reward on the step that fails, so its return
is exactly ``-score``. The same two functions serve the env, ``simulate``, the batch engine,
the solvers and the leaderboard.
"""

from __future__ import annotations

import math
from enum import IntEnum

from ua_env.physics.jit import kernel

__all__ = ["Outcome", "check_reward_scale", "failure_penalty", "penalised_score"]


class Outcome(IntEnum):
    """How a rollout ended. The integer values are what the batch engine returns."""

    #: ran the whole horizon without collision or singularity
    COMPLETED = 0
    #: some link touched an obstacle (signed distance <= 0) after a step
    COLLISION = 1
    #: the active PSC was inadmissible (amplification above the singularity limit)
    SINGULAR = 2
    #: a non-finite state, or a speed or angle error beyond the scenario's limits
    DIVERGED = 3

    @property
    def label(self) -> str:
        return self.name.lower()

    @classmethod
    def parse(cls, value: int | str | Outcome) -> Outcome:
        if isinstance(value, str):
            return cls[value.upper()]
        return cls(int(value))


@kernel
def failure_penalty(energy, steps_run, n_steps, step_cost_bound):
    """What a failure after ``steps_run`` of ``n_steps`` steps with ``energy`` adds to it."""
    mean_cost = energy / max(steps_run, 1)
    return (2 * n_steps - steps_run + 1) * step_cost_bound + mean_cost - energy


@kernel
def penalised_score(energy, outcome, steps_run, n_steps, step_cost_bound):
    """The score of a rollout: its energy, plus :func:`failure_penalty` if it failed."""
    if outcome == 0:
        return energy
    return energy + failure_penalty(energy, steps_run, n_steps, step_cost_bound)


def check_reward_scale(value) -> float:
    """The envs' ``reward_scale`` (rewards are ``-reward_scale`` times score increments),
    checked: a finite positive number."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"reward_scale must be a finite number, got {value!r}")
    if value <= 0:
        raise ValueError(f"reward_scale must be positive, got {value!r}")
    return float(value)
