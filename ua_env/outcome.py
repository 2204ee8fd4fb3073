"""How a rollout ends, and the penalised score that ranks every rollout (DESIGN.md section 5).

A rollout ends in exactly one :class:`Outcome`. Its cost ``energy`` is eq. (21) summed over
the steps it ran. Its **score**, the number every solver minimises and the env's return
negates, is

* ``energy`` for a completed rollout, and
* ``energy + (2 N - k + 1) * C`` for a failed one that ran k of its N steps,

where ``C = sum_i W_i max_angle_error^2 + sum_i W_{n+i} max_speed^2`` bounds e^T W e at any
state that has not diverged (``Model.step_cost_bound``). So:

* every failure scores above ``N * C``, the most a completed rollout can cost: any
  completed collision-free rollout ranks above any failure;
* a failure after k1 steps scores at least as much as one after k2 > k1 steps, because the
  steps k1+1..k2 of the later one cost at most C each: failing early never pays. (With a
  flat penalty a learner learns to crash at once; see DESIGN.md section 5.)

The same function, :func:`penalised_score`, serves the env, ``simulate``, the batch engine,
the solvers and the leaderboard.
"""

from __future__ import annotations

from enum import IntEnum

from ua_env.jit import kernel

__all__ = ["Outcome", "penalised_score", "failure_penalty"]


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
def failure_penalty(steps_run, n_steps, step_cost_bound):
    """What a failure after ``steps_run`` of ``n_steps`` steps adds to its energy."""
    return (2 * n_steps - steps_run + 1) * step_cost_bound


@kernel
def penalised_score(energy, outcome, steps_run, n_steps, step_cost_bound):
    """The score of a rollout: its energy, plus :func:`failure_penalty` if it failed."""
    if outcome == 0:
        return energy
    return energy + failure_penalty(steps_run, n_steps, step_cost_bound)
