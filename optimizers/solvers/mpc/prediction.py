"""What MPC's replanner predicts: :func:`predict_rests` rolls candidate rests of a switching
sequence from one measured state to the horizon (:mod:`optimizers.solvers.mpc.solver`,
docs/robustness.md "Closed loop: mpc")."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ua_env.physics.model_batch import take_rows
from ua_env.physics.outcome import final_errors, penalised_score
from ua_env.rollouts.batch import advance_states, resolve_models
from ua_env.rollouts.controller_memory import ControllerMemory, empty_memory, has_memory
from ua_env.scenarios.scenario import Scenario

__all__ = ["Prediction", "predict_rests", "prediction_memory", "rest_costs", "sensor_sigma"]


def sensor_sigma(scenario: Scenario) -> np.ndarray:
    """The standard deviations (2n) by which MPC weighs a measured state ``[q, qdot]``:
    the scenario's sensor noise, at least 1e-4 rad and 1e-3 rad/s (so that a noise-free
    scenario still has a finite likelihood)."""
    n, u = scenario.n_joints, scenario.uncertainty
    return np.concatenate([np.full(n, max(u.q_noise, 1e-4)), np.full(n, max(u.qd_noise, 1e-3))])


@dataclasses.dataclass(frozen=True)
class Prediction:
    """Per candidate rest (B rows), as the nominal model predicts it from one state."""

    energy: np.ndarray  # eq. (21) over the intervals predicted
    outcome: np.ndarray  # 0 completed, else the Outcome that ended it
    steps: np.ndarray  # RK4 steps run from the scenario's start (the intervals before included)
    min_clearance: np.ndarray  # [m] over the intervals predicted
    final_error: np.ndarray  # [rad] max_i |q_i - q_d,i| of the last state predicted

    def interval_rows(self, scenario: Scenario, interval: int) -> float:
        """The kernel's work: row-intervals run from ``interval`` on (a failed row stops
        early)."""
        return float(np.sum(self.steps)) / scenario.steps_per_interval - len(self.steps) * interval


def prediction_memory(models, state, memory: ControllerMemory | None, rows: int):
    """The controller memory a prediction on ``models`` (a scenario, Model or ModelBatch)
    starts from at the measured ``state``, for ``rows`` rows: None when the models'
    controllers remember nothing; else ``memory`` (one row: what the controller's own
    model remembers, :class:`~optimizers.solvers.mpc.solver.MPCPolicy`) fitted to the
    models' longest delay, and without one (a model with memory the nominal one lacks)
    the measured state in every measurement and u_{k-1} = 0."""
    batch, _ = resolve_models(models)
    if not has_memory(batch).any():
        return None
    delay = int(np.max(np.where(batch.sample_hold, batch.delay_steps, 0)))
    state = np.asarray(state, dtype=np.float64)
    if memory is None:
        memory = empty_memory(1, 0, len(state), int(batch.m[0]))
    return memory.take(np.zeros(rows, dtype=np.int64)).fitted(delay, state)


def predict_rests(
    scenario: Scenario, state, interval: int, rests, *, models=None, virtual_force=True,
    memory: ControllerMemory | None = None, starts=None,
):  # fmt: skip
    """Roll every row of ``rests`` (B, K - interval) from ``state`` at ``interval`` to the
    horizon: one :func:`ua_env.advance_states` call per interval for all rows still
    running. On ``scenario``'s model, or with ``models`` (a ModelBatch of B rows) row b on
    model b; ``starts`` (B, 2n), if given, starts row b from its own state instead (the
    filter's members, :class:`~optimizers.solvers.mpc.estimation.ArmEnsemble`). A digital
    controller's memory starts as :func:`prediction_memory` makes it from ``memory`` at
    ``state`` and is carried on. Returns a :class:`Prediction`."""
    rests = np.asarray(rests, dtype=np.int64)
    rows = rests.shape[0]
    memory = prediction_memory(scenario if models is None else models, state, memory, rows)
    if starts is None:
        x = np.repeat(np.asarray(state, dtype=np.float64)[None, :], rows, axis=0)
    else:
        x = np.array(starts, dtype=np.float64).reshape(rows, -1)
    energy = np.zeros(rows)
    outcome = np.zeros(rows, dtype=np.int8)
    steps = np.full(rows, interval * (scenario.n_steps // scenario.n_intervals), dtype=np.int64)
    clearance = np.full(rows, math.inf)
    alive = np.arange(rows)
    for column, j in enumerate(range(interval, scenario.n_intervals)):
        if models is None:
            plants = scenario
        else:  # the running rows' models (all of them until a row fails)
            plants = models if len(alive) == rows else take_rows(models, alive)
        step = advance_states(plants, x[alive], j, rests[alive, column],
                              virtual_force=virtual_force, memory=memory)  # fmt: skip
        if step.memory is not None:
            memory = step.memory.take(step.completed)
        energy[alive] += step.energy
        clearance[alive] = np.minimum(clearance[alive], step.min_clearance)
        outcome[alive] = step.outcome
        x[alive] = step.state
        steps[alive] += step.steps
        alive = alive[step.completed]
        if len(alive) == 0:
            break
    final_error = final_errors(x, scenario.goal, scenario.n_joints)
    return Prediction(energy, outcome, steps, clearance, final_error)


def rest_costs(scenario: Scenario, pred: Prediction, step_cost_bound: float, margin: float,
               goal_margin: float = 0.0, goal_band: float = 0.0):  # fmt: skip
    """The replanner's cost of each predicted rest (:mod:`optimizers.solvers.mpc.solver`):
    its penalised score (eq. (21) over the intervals predicted, a failure or a missed goal
    charged as :func:`~ua_env.physics.outcome.penalised_score` charges it, the goal's
    tolerance narrowed by ``goal_margin`` [rad]), and with a clearance ``margin`` > 0 the
    energy of a rest that reaches the goal but passes closer than the margin scaled by
    ``1 + (margin - c) / margin``; with a ``goal_band`` > 0 [rad] the energy of a rest that
    reaches the goal with a final error e beyond the tolerance less the band is scaled by
    ``1 + (e - (tolerance - goal_band)) / goal_band`` (up to 2x at the tolerance), both
    scalings multiplied."""
    tolerance = scenario.goal_tolerance - goal_margin
    cost = np.array([
        penalised_score(e, o, s, scenario.n_steps, step_cost_bound, error, tolerance)
        for e, o, s, error in zip(pred.energy, pred.outcome, pred.steps, pred.final_error,
                                  strict=True)
    ])  # fmt: skip
    reached = (pred.outcome == 0) & (pred.final_error <= tolerance)  # misses rank below
    if margin > 0:
        short = reached & (pred.min_clearance < margin)
        cost[short] *= 1.0 + (margin - pred.min_clearance[short]) / margin
    if goal_band > 0:
        edge = reached & (pred.final_error > tolerance - goal_band)
        cost[edge] *= 1.0 + (pred.final_error[edge] - (tolerance - goal_band)) / goal_band
    return cost
