"""How a rollout ends, whether it reaches its goal, and the penalised score that ranks every
rollout (docs/outcomes.md).

A rollout ends in exactly one :class:`Outcome`. Its cost ``energy`` is eq. (21) summed over
the steps it ran. A completed rollout *reaches the goal* when its final angles lie within
the scenario's ``goal_tolerance`` of the goal, ``e_f = max_i |q_i(T) - q_d,i| <= tol``
(:func:`goal_error`). Its **score**, the number every solver minimises and the env's return
negates, is

* ``energy`` for a completed rollout that reaches the goal;
* ``N C + C (1 - tol / e_f)`` for a completed rollout that misses it (:func:`goal_miss_penalty`);
* ``(2 N - k + 1) * C + energy / max(k, 1)`` for a failed one that ran k of its N steps,

where ``C = sum_i W_i max_angle_error^2 + sum_i W_{n+i} max_speed^2`` bounds e^T W e at any
state that has not diverged (``Model.step_cost_bound``). So, with three bands:

* a completed rollout costs at most ``N C``: **every rollout that reaches the goal ranks
  above every one that misses it**, and misses rank by how far they end from the goal
  (``[N C, (N + 1) C)``): eq. (21) over a fixed horizon does not ask for the goal, and
  without this band a plan that trades the goal for a cheaper path would win
  (docs/outcomes.md, "Reaching the goal");
* every failure scores at least ``(N + 1) C``: any completed collision-free rollout, goal
  reached or not, ranks above any failure. Every step a failed rollout did not run is
  charged at C (docs/outcomes.md, "The score"), and its energy enters as its mean cost per
  step run, which also lies in [0, C];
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

``score = energy + failure_penalty(energy, k, N, C)`` for a failure and ``energy +
goal_miss_penalty(energy, e_f, tol, N, C)`` for a completed rollout: the env pays either as
an extra negative reward on the episode's last step, so its return is exactly ``-score``.
The same functions serve the env, ``simulate``, the batch engine, the solvers and the
leaderboard.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from ua_env.io.checks import check_number
from ua_env.physics.jit import kernel

__all__ = [
    "Outcome",
    "check_reward_scale",
    "failure_penalty",
    "goal_error",
    "final_errors",
    "goal_miss_penalty",
    "penalised_score",
    "reaches_goal",
]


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
def goal_error(x, goal, n):
    """``max_i |x_i - goal_i|`` over the n joint angles of the state ``x`` [rad]."""
    error = 0.0
    for i in range(n):
        error = max(error, abs(x[i] - goal[i]))
    return error


def final_errors(states, goal, n: int):
    """``max_i |q_i - q_d,i|`` [rad] of each state of ``states`` (..., 2n) against ``goal``
    (2n, or one per state): :func:`goal_error` for arrays, outside compiled code."""
    states, goal = np.asarray(states, dtype=np.float64), np.asarray(goal, dtype=np.float64)
    return np.max(np.abs(states[..., :n] - goal[..., :n]), axis=-1)


def reaches_goal(outcome, final_error, goal_tolerance):
    """Whether a rollout reached its goal: it completed (``outcome`` 0) and ends within
    ``goal_tolerance`` of it. Scalars or arrays (element-wise)."""
    return np.logical_and(np.asarray(outcome) == 0, np.asarray(final_error) <= goal_tolerance)


@kernel
def goal_miss_penalty(energy, final_error, goal_tolerance, n_steps, step_cost_bound):
    """What ending ``final_error`` from the goal adds to a completed rollout's ``energy``:
    0 within ``goal_tolerance``, else the difference to ``N C + C (1 - tol / e_f)``."""
    if final_error <= goal_tolerance:
        return 0.0
    missed = n_steps * step_cost_bound + step_cost_bound * (1.0 - goal_tolerance / final_error)
    return missed - energy


@kernel
def penalised_score(energy, outcome, steps_run, n_steps, step_cost_bound, final_error,
                    goal_tolerance):  # fmt: skip
    """The score of a rollout: its energy, plus :func:`goal_miss_penalty` if it completed
    and :func:`failure_penalty` if it failed. ``final_error`` is :func:`goal_error` of the
    last state (read only if the rollout completed)."""
    if outcome == 0:
        return energy + goal_miss_penalty(
            energy, final_error, goal_tolerance, n_steps, step_cost_bound
        )
    return energy + failure_penalty(energy, steps_run, n_steps, step_cost_bound)


def check_reward_scale(value) -> float:
    """The envs' ``reward_scale`` (rewards are ``-reward_scale`` times score increments),
    checked: a finite positive number."""
    return check_number("reward_scale", value, above=0)
