"""The rules of an episode, written once for the scalar env and the vector engine.

One call of :func:`play_interval` is one env step: it holds a PSC for one switching interval
(:func:`ua_env.physics.integrator.advance`) and applies the episode's rules to what happened
(docs/env.md, docs/outcomes.md):

* the **reward** is minus the interval's energy (the step costs of eq. (21));
* if the interval **failed** (collision, singular PSC, divergence), the reward also loses
  :func:`~ua_env.physics.outcome.failure_penalty`, so that the episode's return is minus its
  penalised score, and the episode ends with that outcome;
* otherwise the episode ends **completed** when it has run the whole horizon, and if its
  final angles miss the goal (farther than the scenario's ``goal_tolerance``) the reward
  also loses :func:`~ua_env.physics.outcome.goal_miss_penalty`, for the same reason;
* the **score** so far is :func:`~ua_env.physics.outcome.penalised_score` of the totals
  (before the end, the energy so far).

:class:`~ua_env.envs.env.UnderactuatedAvoidEnv` calls :func:`play_interval` from Python
(the torque env :func:`play_torques`, the same rules after a control period of given
torques);
:class:`~ua_env.envs.episodes.EpisodeBatch` inlines :func:`play_interval_inline` into its parallel
loop. The same compiled code runs in both, so they agree to the last bit.
"""

from __future__ import annotations

from ua_env.physics.integrator import advance, reported_clearance
from ua_env.physics.jit import inline_kernel, kernel
from ua_env.physics.open_loop import drive
from ua_env.physics.outcome import failure_penalty, goal_error, goal_miss_penalty, penalised_score

__all__ = ["RUNNING", "judge_interval", "play_interval", "play_interval_inline", "play_torques"]

#: The outcome of an episode that has not ended (the ended ones are Outcome values).
RUNNING = -1


@inline_kernel
def play_interval_inline(model, ws, x, steps, energy, min_clear, psc, virtual_force, states,
                         clearances, torques):  # fmt: skip
    """:func:`play_interval`, inlined into compiled callers."""
    status, interval_energy, steps_run, clear = advance(
        model, ws, x, steps, psc, model.steps_per_interval, virtual_force, states, clearances,
        torques,
    )  # fmt: skip
    return judge_interval(model, x, steps, energy, min_clear, status, interval_energy,
                          steps_run, clear)  # fmt: skip


@inline_kernel
def judge_interval(model, x, steps, energy, min_clear, status, interval_energy, steps_run,
                   clear):  # fmt: skip
    """The episode's rules applied to one env step that ran ``steps_run`` RK4 steps from
    ``steps`` with ``(status, interval_energy, clear)`` (as the engines return them, the
    clearance still in the core's units) and left the state ``x``: the return values of
    :func:`play_interval`. The PSC env and the torque env judge their steps by this."""
    clear = reported_clearance(clear)
    steps += steps_run
    energy += interval_energy
    if clear < min_clear:
        min_clear = clear
    reward = -interval_energy
    outcome = RUNNING
    final_error = 0.0  # read only once the episode has completed
    if status != 0:
        reward -= failure_penalty(energy, steps, model.n_steps, model.step_cost_bound)
        outcome = status
    elif steps >= model.n_steps:
        outcome = 0
        final_error = goal_error(x, model.goal, model.n)
        reward -= goal_miss_penalty(
            energy, final_error, model.goal_tolerance, model.n_steps, model.step_cost_bound
        )
    score = penalised_score(energy, max(outcome, 0), steps, model.n_steps, model.step_cost_bound,
                            final_error, model.goal_tolerance)  # fmt: skip
    return steps, energy, min_clear, steps_run, interval_energy, clear, reward, outcome, score


@kernel
def play_interval(model, ws, x, steps, energy, min_clear, psc, virtual_force, states,
                  clearances, torques):  # fmt: skip
    """One env step of an episode at ``steps`` RK4 steps with totals ``energy``, ``min_clear``.

    Advances the state ``x`` in place by one interval under PSC ``psc`` (recording into
    ``states``, ``clearances``, ``torques`` as :func:`~ua_env.physics.integrator.advance`
    does) and returns ``(steps, energy, min_clear, steps_run, interval_energy,
    interval_clearance, reward, outcome, score)``: the new totals, the interval's own figures
    (clearances in metres, inf without obstacles), the unscaled reward, the outcome
    (:data:`RUNNING` while the episode goes on, else an Outcome value) and the score so far.
    """
    return play_interval_inline(model, ws, x, steps, energy, min_clear, psc, virtual_force,
                                states, clearances, torques)  # fmt: skip


@kernel
def play_torques(model, ws, x, steps, energy, min_clear, torques, n_steps, states, clearances):
    """One step of a torque episode (:mod:`ua_env.envs.torque_env`): the motor torques
    ``torques`` (1, m) held for ``n_steps`` RK4 steps from ``steps``
    (:func:`ua_env.physics.open_loop.drive`), judged by the rules of :func:`play_interval`,
    with its return values."""
    status, interval_energy, steps_run, clear = drive(
        model, ws, x, steps, torques, n_steps, states, clearances
    )
    return judge_interval(model, x, steps, energy, min_clear, status, interval_energy,
                          steps_run, clear)  # fmt: skip
