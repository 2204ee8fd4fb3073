"""Replay a motor-torque sequence on the physical plant: :func:`simulate_torques`.

A PSC plan is one way to command the arm's motors; an optimal-control solver
(``optimizers.trajopt``) or a torque policy (``UnderactuatedAvoidTorque-v0``) commands them
directly. :func:`simulate_torques` plays such torques on the scenario's arm with the
physical plant's semantics and judges the motion exactly as :func:`ua_env.simulate` judges
a plan: the same outcomes, energy, goal test and score, so the two compare number for number.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ua_env.io.checks import as_array
from ua_env.physics.integrator import clearance_at, reported_clearance, state_derivative
from ua_env.physics.model import make_workspace, model_for
from ua_env.physics.open_loop import drive
from ua_env.physics.outcome import Outcome, goal_error, penalised_score
from ua_env.physics.rk4 import rk4_stage_into, rk4_stage_time
from ua_env.rollouts.simulate import SimulationResult
from ua_env.scenarios.scenario import Scenario

__all__ = ["applied_torques", "check_torques", "simulate_torques"]


def check_torques(torques, n_steps: int, limits: np.ndarray) -> np.ndarray:
    """``torques`` as a float64 (n_steps, m) array, refused (one-line ``ValueError``) if it
    has another shape, a non-finite entry or an entry beyond its motor's limit
    (``limits``, (m,), inf for none)."""
    m = limits.shape[0]
    tau = as_array("torques", torques, np.float64)
    if tau.shape != (n_steps, m):
        raise ValueError(
            f"torques must have shape (N, m) = ({n_steps}, {m}), one torque per motor per "
            f"integration step; got shape {tau.shape}"
        )
    bad = ~np.isfinite(tau)
    if bad.any():
        k, a = np.argwhere(bad)[0]
        raise ValueError(f"torques[{k}, {a}] is not finite ({float(tau[k, a])})")
    over = np.abs(tau) > limits
    if over.any():
        k, a = np.argwhere(over)[0]
        raise ValueError(
            f"torques[{k}, {a}] = {float(tau[k, a])!r} N m exceeds motor {a}'s limit "
            f"limits.torque[{a}] = {float(limits[a])!r} N m"
        )
    return np.ascontiguousarray(tau)


def simulate_torques(scenario: Scenario | str | Path, torques) -> SimulationResult:
    """Play the motor ``torques`` on ``scenario``'s arm from its start state.

    Args:
        scenario: a :class:`~ua_env.scenarios.scenario.Scenario`, a built-in name or a TOML
            path. Its arm moves as on the physical plant (docs/robustness.md), whatever its
            ``plant`` key says: there is no controller to run.
        torques: shape (N, m), N = ``scenario.n_steps`` integration steps (horizon /
            time step) and m actuated joints in ``arm.active`` order [N m]. Row k acts
            during step k, held over all four RK4 stages. The scenario's ``[limits]
            torque`` are refused, not clipped: an entry beyond its motor's limit is a
            one-line ``ValueError``, as is a non-finite entry or another shape.

    The motors act on the actuated joints only and nothing on a passive one: no virtual
    force, no PSC (:mod:`ua_env.physics.open_loop`). The rollout is judged as
    :func:`ua_env.simulate` judges one: divergence, eq. (21)'s energy of the steps that
    ran, a collision of the arm with an obstacle after any step, the goal test and the
    penalised score; a run cannot be "singular". The result is a
    :class:`~ua_env.rollouts.simulate.SimulationResult` whose ``sequence`` is empty,
    ``controllers`` -1 (no PSC) and ``torques`` the rows that ran.

    >>> import dataclasses, numpy as np, ua_env
    >>> paper = dataclasses.replace(ua_env.load_scenario("paper"), plant="physical")
    >>> ua_env.simulate_torques(paper, np.zeros((1000, 2))).outcome.label  # at rest
    'completed'
    """
    scenario, model = model_for(scenario)
    tau = check_torques(torques, model.n_steps, model.torque_limit)
    ws = make_workspace(model)
    n_steps, n2 = model.n_steps, 2 * model.n
    states = np.zeros((n_steps + 1, n2))
    clearances = np.zeros(n_steps + 1)
    x = model.start.copy()
    states[0] = x
    clearances[0] = start_clear = clearance_at(model, ws, 0.0, x)
    status, energy, steps, min_clear = drive(model, ws, x, 0, tau, n_steps, states, clearances)
    min_clear = min(min_clear, start_clear)
    final_error = goal_error(states[steps], model.goal, model.n)
    score = penalised_score(energy, status, steps, model.n_steps, model.step_cost_bound,
                            final_error, model.goal_tolerance)  # fmt: skip
    return SimulationResult(
        scenario=scenario,
        sequence=np.zeros(0, dtype=np.int64),
        virtual_force=False,
        outcome=Outcome(status),
        energy=float(energy),
        score=float(score),
        steps=int(steps),
        min_clearance=float(reported_clearance(min_clear)),
        times=np.arange(steps + 1) * model.time_step,
        states=states[: steps + 1],
        clearances=clearances[: steps + 1],
        torques=tau[:steps].copy(),
        controllers=np.full(steps, -1, dtype=np.int64),
    )


#: The weights of classic RK4's four slopes (``rk4_combine_into``): the step's motion is
#: their weighted mean, so its torques are averaged with the same weights.
_RK4_WEIGHTS = np.array([1.0, 2.0, 2.0, 1.0]) / 6.0


def applied_torques(result: SimulationResult) -> np.ndarray:
    """The motor torques a PSC plan applied on the physical plant, as a torque sequence.

    ``result`` is :func:`ua_env.simulate` of a plan on a scenario with ``plant =
    "physical"``. The closed loop computes new torques at every RK4 stage
    (``result.torques`` records the first stage's); this recomputes all four stages of
    each step from the recorded states, with the engine's own
    :func:`~ua_env.physics.integrator.state_derivative`, and returns their RK4-weighted
    mean, (steps, m) [N m]: the constant torque closest to what the step applied, so
    that :func:`simulate_torques` of it follows the plan (to the replay's open-loop
    sensitivity: docs/trajopt.md).
    """
    scenario, model = model_for(result.scenario)
    if not scenario.plant_spec.is_physical or result.sequence.size == 0:
        raise ValueError("applied_torques needs a PSC plan simulated on the physical plant")
    ws = make_workspace(model)
    h, n2 = model.time_step, 2 * model.n
    slopes = np.zeros((4, n2))
    motors = np.zeros((4, model.m))
    out = np.zeros((result.steps, model.m))
    stage = np.zeros(n2)
    for k in range(result.steps):
        x = result.states[k]
        stage[:] = x
        for s in range(4):
            if s > 0:
                rk4_stage_into(x, slopes, s - 1, h, stage, n2)
            t = rk4_stage_time(k * h, h, s)
            state_derivative(model, ws, t, stage, int(result.controllers[k]),
                             result.virtual_force, slopes[s])  # fmt: skip
            motors[s] = ws.motor
        out[k] = _RK4_WEIGHTS @ motors
    return out
