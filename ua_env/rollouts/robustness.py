"""How a plan fares on many sampled true plants: :func:`evaluate_robustness` and its
:class:`RobustnessReport` (docs/robustness.md, "Robust evaluation").

A *plan* is either an open-loop switching sequence (K PSC indices), played on every sampled
plant in one :func:`ua_env.simulate_batch` call, or a closed-loop *policy*, a callable

    policy(observations, measured, interval) -> pscs

called once per switching interval for the whole batch of plants still running, with the
observations the env would make from the measured (noisy) state, ``(B, 9 n + 1)`` float32
(the env's layout, computed with the nominal model: the controller's knowledge), the
measured states themselves ``(B, 2 n)`` float64 ``[q, qdot]``, and the interval index; it
returns one PSC index per row (integers). The plants then advance one interval each in one
:func:`ua_env.advance_states` call, a digital controller's memory carried from one call to
the next. The measured state the policy sees is exactly the one
the controller sees at that step (the same counter-based noise draw). A policy that keeps
state per plant (a controller per draw, e.g.
:class:`optimizers.solvers.mpc.batch.MPCBatchPolicy`) sets the attribute
``wants_rows = True``; it is then also given ``rows=``, the (B,) indices of the draws passed
(a draw whose rollout failed is not passed again).

The statistics, over the n draws:

* success: the rollouts that reached the goal, i.e. completed (no collision, singularity
  or divergence) and ended within the scenario's ``goal_tolerance`` of it, with a 95 %
  Wilson score interval; ``completions`` counts the completed ones, goal or not;
* ``energy_mean``: the mean E (eq. 21) of the successful rollouts (None if none succeeded);
* ``score_mean`` and ``score_cvar``: the mean, and the CVaR at level ``alpha`` (0.9), of
  the penalised score (:mod:`ua_env.physics.outcome`), so failures count, at their
  failure penalty: CVaR_alpha is the mean of the worst ceil((1 - alpha) n) scores;
* quantiles of the final angle error max_i |q_i - q_goal,i| and of the min clearance.

Seeds. An evaluation draws from :data:`EVALUATION_SEED` by default, a seed of the range
:data:`EVALUATION_SEEDS` = [2**31, 2**32) reserved for evaluation: the solvers' and the
commands' seeds are small integers (0 by default; a robust solver's training plants are
``sample_models(scenario, M, seed)`` of its run's seed), the robust env's training resets
draw plant seeds at or above 2**32 (:data:`ua_env.envs.plant_draws.TRAINING_PLANT_SEED_MIN`)
and PPO's validation plants are seeds 20 000 .. 20 099. So a default evaluation never
replays a plan's or a policy's own training plants.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ua_env.io.checks import as_array, check_int, check_number
from ua_env.io.cost import check_job_cost
from ua_env.physics.integrator import clearance_at, reported_clearance
from ua_env.physics.model import compile_model, make_workspace
from ua_env.physics.model_batch import ModelBatch, batch_rows, row_model, take_rows
from ua_env.physics.observation import observation_bounds, observation_size, observe_into
from ua_env.physics.outcome import (
    Outcome,
    final_errors,
    goal_error,
    penalised_score,
    reaches_goal,
)
from ua_env.physics.plant import measured_state
from ua_env.rollouts.batch import advance_states, simulate_batch
from ua_env.rollouts.sampling import sample_models
from ua_env.rollouts.simulate import validate_sequence
from ua_env.scenarios.scenario import Scenario, load_scenario

__all__ = [
    "EVALUATION_SEED",
    "EVALUATION_SEEDS",
    "QUANTILES",
    "Policy",
    "RobustnessReport",
    "ask_policy",
    "cvar",
    "evaluate_robustness",
    "policy_observations",
    "wilson_interval",
]

#: The quantile levels the report gives of the final error and the clearance.
QUANTILES = (0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0)

#: Seeds reserved for evaluation (see the module docstring): no solver, command or env
#: trains on them by default.
EVALUATION_SEEDS = range(2**31, 2**32)
#: The default seed of :func:`evaluate_robustness` and :func:`ua_env.robustness_sweep`.
EVALUATION_SEED = EVALUATION_SEEDS.start

#: A closed-loop policy: (observations (B, 9n+1) float32, measured (B, 2n), interval) -> (B,)
Policy = Callable[[np.ndarray, np.ndarray, int], Any]


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % for the default z)."""
    if n <= 0:
        return (0.0, 1.0)
    p = successes / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    # At 0 or n successes one end is exactly 0 or 1 (rounding would miss it).
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return (low, high)


def cvar(values, alpha: float = 0.9) -> float:
    """CVaR_alpha of a cost: the mean of the worst (largest) ceil((1 - alpha) n) values."""
    alpha = check_number("alpha", alpha, minimum=0.0, below=1.0)
    v = np.sort(np.asarray(values, dtype=np.float64))[::-1]
    if v.size == 0:
        raise ValueError("cvar of no values")
    tail = max(1, math.ceil((1.0 - alpha) * v.size - 1e-9))
    return float(v[:tail].mean())


def _quantiles(values: np.ndarray) -> dict[str, float | None]:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return {f"q{int(round(100 * q)):02d}": None for q in QUANTILES}
    return {f"q{int(round(100 * q)):02d}": float(np.quantile(finite, q)) for q in QUANTILES}


@dataclass(frozen=True)
class RobustnessReport:
    """Per-draw results of :func:`evaluate_robustness` and their statistics.

    Attributes:
        scenario: the nominal scenario's name.
        mode: ``"open-loop"`` or ``"closed-loop"``.
        heldout: whether the draws were the scenario's held-out set.
        seed: the draws' seed (None for the held-out set).
        alpha: the CVaR level.
        goal_tolerance: the scenario's (docs/outcomes.md): a draw *succeeds* when it
            completes within it of the goal; one that completes farther away is counted
            in :attr:`completions` but is no success.

    The per-draw arrays, each (n,): ``outcome`` (:class:`~ua_env.physics.outcome.Outcome`
    values), ``energy``, ``score``, ``steps``, ``min_clearance`` and ``final_error``
    (max_i |q_i - q_goal,i| at the last accepted true state [rad]).
    """

    scenario: str
    mode: str
    heldout: bool
    seed: int | None
    alpha: float
    outcome: np.ndarray
    energy: np.ndarray
    score: np.ndarray
    steps: np.ndarray
    min_clearance: np.ndarray
    final_error: np.ndarray
    goal_tolerance: float

    @property
    def n_models(self) -> int:
        return int(self.outcome.shape[0])

    @property
    def reached_goal(self) -> np.ndarray:
        """(n,) bool: the draws that completed within the goal tolerance."""
        return reaches_goal(self.outcome, self.final_error, self.goal_tolerance)

    @property
    def successes(self) -> int:
        """Draws that reached the goal with no failure."""
        return int(np.sum(self.reached_goal))

    @property
    def completions(self) -> int:
        """Draws that ran the whole horizon without a failure, goal reached or not."""
        return int(np.sum(self.outcome == Outcome.COMPLETED))

    @property
    def success_rate(self) -> float:
        return self.successes / self.n_models

    @property
    def success_interval(self) -> tuple[float, float]:
        """The 95 % Wilson interval of the success rate."""
        return wilson_interval(self.successes, self.n_models)

    @property
    def energy_mean(self) -> float | None:
        """Mean E of the successful rollouts, those that reached the goal (None if none did)."""
        done = self.reached_goal
        return float(self.energy[done].mean()) if done.any() else None

    @property
    def score_mean(self) -> float:
        return float(self.score.mean())

    @property
    def score_cvar(self) -> float:
        """CVaR at ``alpha`` of the penalised score (failures at their penalty)."""
        return cvar(self.score, self.alpha)

    def outcome_counts(self) -> dict[str, int]:
        return {o.label: int(np.sum(self.outcome == o)) for o in Outcome}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready statistics (no per-draw arrays)."""
        low, high = self.success_interval
        return {
            "scenario": self.scenario,
            "mode": self.mode,
            "heldout": self.heldout,
            "seed": self.seed,
            "n_models": self.n_models,
            "successes": self.successes,
            "success_rate": self.success_rate,
            "completions": self.completions,
            "goal_tolerance": self.goal_tolerance,
            "success_interval_95": [low, high],
            "energy_mean_reached": self.energy_mean,
            "score_mean": self.score_mean,
            "score_cvar": self.score_cvar,
            "cvar_alpha": self.alpha,
            "outcomes": self.outcome_counts(),
            "final_error_quantiles": _quantiles(self.final_error),
            "min_clearance_quantiles": _quantiles(self.min_clearance),
        }

    def summary(self) -> str:
        """A few human-readable lines."""
        d = self.to_dict()
        low, high = d["success_interval_95"]
        energy = "n/a" if self.energy_mean is None else f"{self.energy_mean:.6g}"
        clear = d["min_clearance_quantiles"]
        err = d["final_error_quantiles"]
        fmt = lambda v, scale=1.0: "n/a" if v is None else f"{v * scale:.2f}"  # noqa: E731
        source = "held-out draws" if self.heldout else f"seed {self.seed}"
        counts = ", ".join(f"{k} {v}" for k, v in d["outcomes"].items())
        return "\n".join(
            [
                f"scenario        {self.scenario} ({self.mode}, {self.n_models} plants, {source})",
                f"success         {self.successes}/{self.n_models} = {self.success_rate:.1%} "
                f"(95 % CI {low:.1%} .. {high:.1%}): reached the goal (within "
                f"{self.goal_tolerance:g} rad) with no failure; {self.completions} completed",
                f"outcomes        {counts}",
                f"E mean          {energy} (rollouts that reached the goal)",
                f"score           mean {self.score_mean:.6g}, "
                f"CVaR-{round(100 * self.alpha)} {self.score_cvar:.6g}",
                f"clearance [mm]  min {fmt(clear['q00'], 1e3)}, 5 % {fmt(clear['q05'], 1e3)}, "
                f"median {fmt(clear['q50'], 1e3)}",
                f"final error     median {fmt(err['q50'])} rad, 95 % {fmt(err['q95'])} rad",
            ]
        )


def _measured_states(batch: ModelBatch, rows: np.ndarray, states: np.ndarray, step: int):
    """The states the controllers of ``rows`` measure at global step ``step``: the true
    ones plus the step's noise draw (:func:`~ua_env.physics.plant.measured_state`)."""
    return np.array(
        [
            measured_state(states[r], step, batch.q_noise[b], batch.qd_noise[b],
                           batch.noise_seed[b])
            for r, b in enumerate(rows)
        ]  # fmt: skip
    ).reshape(states.shape)


def policy_observations(nominal, ws, step: int, measured: np.ndarray, bounds) -> np.ndarray:
    """What a policy observes at global step ``step`` of the measured states ``measured``
    (B, 2n): the env's observations, computed with the nominal model ``nominal`` (workspace
    ``ws``) and clipped to ``bounds`` (``observation_bounds``) as the env clips them."""
    low, high = bounds
    obs = np.zeros(observation_size(nominal.n))
    observations = np.zeros((measured.shape[0], obs.size), dtype=np.float32)
    for r in range(measured.shape[0]):
        observe_into(nominal, ws, step * nominal.time_step, measured[r], obs)
        observations[r] = np.clip(obs.astype(np.float32), low, high)
    return observations


def ask_policy(policy: Policy, observations, measured, interval: int, rows) -> np.ndarray:
    """The PSCs ``policy`` chooses for the rows ``rows`` (passed as ``rows=`` to a policy
    with ``wants_rows``); a ``TypeError`` unless it returns one integer per row."""
    if getattr(policy, "wants_rows", False):
        pscs = policy(observations, measured, interval, rows=np.array(rows, copy=True))
    else:
        pscs = policy(observations, measured, interval)
    pscs = as_array("the policy's PSCs", pscs)
    if pscs.shape != (len(rows),) or not np.issubdtype(pscs.dtype, np.integer):
        raise TypeError(
            f"the policy must return {len(rows)} integer PSC indices, got "
            f"{pscs.dtype} of shape {pscs.shape}"
        )
    return pscs


def _closed_loop(scenario: Scenario, batch: ModelBatch, policy: Policy):
    """Run ``policy`` on every row of ``batch``: per-row outcome, energy, steps, clearance,
    final state, as :func:`simulate_batch` would give for the sequences it chose."""
    nominal = compile_model(scenario)
    ws = make_workspace(nominal)
    rows_total = batch_rows(batch)
    bounds = observation_bounds(scenario, nominal)
    states = np.repeat(np.asarray(nominal.start)[None, :], rows_total, axis=0)
    energy = np.zeros(rows_total)
    steps = np.zeros(rows_total, dtype=np.int64)
    status = np.zeros(rows_total, dtype=np.int64)
    clearance = np.array(
        [clearance_at(row_model(batch, b), ws, 0.0, states[b]) for b in range(rows_total)]
    )
    running = np.arange(rows_total)
    memory = None
    for interval in range(nominal.n_intervals):
        if running.size == 0:
            break
        step = interval * nominal.steps_per_interval
        measured = _measured_states(batch, running, states[running], step)
        observations = policy_observations(nominal, ws, step, measured, bounds)
        pscs = ask_policy(policy, observations, measured, interval, running)
        result = advance_states(take_rows(batch, running), states[running], interval, pscs,
                                memory=memory)  # fmt: skip
        # the digital controllers' memory (None without one) follows the running rows
        memory = None if result.memory is None else result.memory.take(result.completed)
        states[running] = result.state
        energy[running] += result.energy
        steps[running] += result.steps
        clearance[running] = np.minimum(clearance[running], result.min_clearance)
        status[running] = result.outcome
        running = running[result.completed]
    bound, tolerance = batch.step_cost_bound, batch.goal_tolerance
    score = np.array(
        [
            penalised_score(energy[b], status[b], steps[b], nominal.n_steps, bound[b],
                            goal_error(states[b], batch.goal[b], nominal.n), tolerance[b])
            for b in range(rows_total)
        ]
    )  # fmt: skip
    clearance = np.array([reported_clearance(c) for c in clearance])
    return status.astype(np.int8), energy, score, steps, clearance, states


def evaluate_robustness(
    scenario: Scenario | str | Path,
    plan,
    *,
    n_models: int = 100,
    seed: int | None = EVALUATION_SEED,
    heldout: bool = False,
    uncertainty=None,
    models: ModelBatch | None = None,
    alpha: float = 0.9,
) -> RobustnessReport:
    """Evaluate ``plan`` on ``n_models`` sampled true plants of ``scenario``.

    Args:
        scenario: the nominal scenario (name, path or Scenario); its ``[uncertainty]``
            table gives the draws unless ``uncertainty`` overrides it.
        plan: K PSC indices (open loop), or a policy (see the module docstring).
        n_models: how many plants.
        seed: the draws' seed (:func:`ua_env.sample_models`); ignored with ``heldout``.
            The default, :data:`EVALUATION_SEED`, is reserved for evaluation: no solver
            trains on its plants by default (see the module docstring).
        heldout: evaluate on the scenario's fixed held-out draws (final reports only).
        uncertainty: an Uncertainty or an ``[uncertainty]`` table replacing the scenario's.
        models: already sampled plants (a ModelBatch from :func:`ua_env.sample_models`)
            instead of drawing them; then n_models, seed, heldout and uncertainty are not
            used.
        alpha: the CVaR level of ``score_cvar``.

    >>> report = evaluate_robustness("paper", [2] * 20, n_models=3)
    >>> report.completions, report.successes   # PSC 2 throughout completes, off the goal
    (3, 0)
    """
    scenario = load_scenario(scenario)
    alpha = check_number("alpha", alpha, minimum=0.0, below=1.0)
    if models is None:
        n_models = check_int("n_models", n_models, minimum=1)
        check_job_cost("evaluate_robustness", rows=n_models, unit="models", scenario=scenario)
        models = sample_models(
            scenario, n_models, None if heldout else seed, heldout=heldout, uncertainty=uncertainty
        )
        used_seed = None if heldout else seed
    else:
        if not isinstance(models, ModelBatch):
            raise TypeError(f"models must be a ModelBatch, got {type(models).__name__}")
        used_seed = None  # not known: the caller drew them
    n = scenario.n_joints
    if callable(plan):
        mode = "closed-loop"
        outcome, energy, score, steps, clearance, final = _closed_loop(scenario, models, plan)
    else:
        mode = "open-loop"
        sequence = validate_sequence(
            plan, scenario.n_intervals, models.psc_controlled.shape[1], name="plan"
        )
        result = simulate_batch(models, sequence[None, :])
        outcome, energy, score, steps = result.outcome, result.energy, result.score, result.steps
        clearance, final = result.min_clearance, result.final_state
    final_error = final_errors(final, scenario.goal, n)
    return RobustnessReport(
        scenario=scenario.name,
        mode=mode,
        heldout=bool(heldout),
        seed=used_seed,
        alpha=float(alpha),
        outcome=np.asarray(outcome, dtype=np.int8),
        energy=np.asarray(energy, dtype=np.float64),
        score=np.asarray(score, dtype=np.float64),
        steps=np.asarray(steps, dtype=np.int64),
        min_clearance=np.asarray(clearance, dtype=np.float64),
        final_error=final_error,
        goal_tolerance=scenario.goal_tolerance,
    )
