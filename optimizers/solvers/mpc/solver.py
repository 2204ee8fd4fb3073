"""Closed-loop receding-horizon control: the policy :class:`MPCPolicy` (the solver ``mpc``,
:mod:`~optimizers.solvers.mpc.nominal_solver`, runs it on the nominal scenario).

An open-loop plan is a whole switching sequence fixed before the motion starts; on an arm
whose parameters differ from the model, or whose sensors are noisy, it drifts, and a plan
that grazes an obstacle on the model hits it on the arm (docs/robustness.md). Model
predictive control closes the loop: at the start of every switching interval j it

1. takes the **measured** state (the true one plus sensor noise; or, with ``track_state``,
   the filter's estimate of the true one),
2. *replans* the rest of the sequence, genes j .. K-1, on the **nominal** model, on M
   sampled **training plants** (``plants``), or on the **identified arm** (``identify``):
   every candidate rest is rolled from that state to the horizon with
   :func:`ua_env.advance_states` (one call per interval for all candidates of a round),
3. applies the first gene of the best rest, and keeps the rest as the next interval's
   warm start (shifted by one interval).

The replanner is the local search of the solver ``receding``
(:func:`optimizers.solvers.receding.neighbours`: gene changes, blocks of up to ``block``
genes, shifts of up to ``shift``), sampled ``batch_size`` candidates at a time with first
improvement and a *kick* out of a local optimum, until ``replan_budget`` candidates are
spent. The shifted previous plan is always the first candidate (and, with ``hysteresis``,
is kept unless a new rest beats it by that fraction), and the single-gene changes of the
gene about to be applied are always in the first batch (the decision feedback acts on now).

A candidate's **cost** is its penalised score from interval j on, its energy scaled up
when it passes closer than ``margin`` to an obstacle
(:func:`~optimizers.solvers.mpc.prediction.rest_costs`: a plan that touches the obstacle
costs twice its energy). With ``plants`` = M > 0 the cost is the mean of those
costs over the M training plants (drawn once per scenario from its ``[uncertainty]``
table, sensor noise left out; see :class:`MPCSettings`): the replanner then prefers rests
that are cheap and safe on the arms the true one may be, the robust objective of
:mod:`optimizers.solvers.robust` evaluated from the measured state. On the nominal model without
noise the prediction is the motion itself (``advance_states`` plays a sequence bit for bit
as ``simulate_batch`` does), and the shifted plan is always a candidate, so with
``margin = 0`` replanning never makes the closed-loop energy worse than the first plan's
(``tests/test_mpc.py``).

With ``identify`` = M, an ensemble Kalman filter
(:class:`optimizers.solvers.mpc.estimation.ArmEnsemble`) takes in each measured interval and the
replanner predicts on its mean arm, one model, from the second interval on; with
``verify`` a new rest must also clear the obstacle on that many of the filter's members
(what the motion leaves possible), or the shifted plan is kept; with ``track_state`` the
filter also estimates the state and the sensor noise, and the replanner plans from the
estimate; with ``verify_cost`` a new rest must also beat the shifted plan on the members;
with ``verify_delay`` it must also clear them under a controller that sees the state late;
with ``guard`` the plan in hand itself is checked on those members at every interval, and
when it fails on one (or, with ``guard_goal``, misses the goal on one) that interval's
search predicts on the members, its cost their mean; with ``rescue_budget`` a search that
ends in trouble goes on (where the guard fired, and with ``lost_rescue`` from other starts
where it did not).

The **first plan** (at :meth:`MPCPolicy.reset`) is the same search from the scenario's start
with the larger ``first_budget``, warm-started from ``initial`` if given, else from the best
constant sequence; it is computed once per scenario and reused by later resets.

As a **solver** (``get_solver("mpc")``), MPC runs its closed loop on the nominal scenario
(no model error, no noise) and returns the sequence it applied; every candidate scored
counts as one evaluation (on M plants too, as with ``robust``). As a **policy**,
``policy.reset(scenario)`` then ``policy(observation, interval) -> PSC index`` at each
interval, where the observation is the measured state ``[q, qdot]`` (2n numbers) or the
env's observation vector (9n + 1, from which q and qdot are read).
:class:`optimizers.solvers.mpc.batch.MPCBatchPolicy` plays one controller per draw under
:func:`ua_env.evaluate_robustness` (``benchmarks/bench_mpc.py``). Both take the settings
of :class:`MPCSettings`.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from typing import Any

import numpy as np

from optimizers.solvers.mpc.controller_delay import (
    ControllerCandidates,
    delay_in_steps,
    late_scenario,
)
from optimizers.solvers.mpc.estimation import ArmEnsemble
from optimizers.solvers.mpc.prediction import (
    predict_rests,
    prediction_memory,
    rest_costs,
    sensor_sigma,
)
from optimizers.solvers.mpc.rest_search import search_elsewhere, search_rest
from optimizers.solvers.mpc.settings import MPCSettings
from ua_env.io.checks import check_int
from ua_env.physics.model import model_for
from ua_env.physics.model_batch import ModelBatch, batch_rows, take_rows
from ua_env.physics.observation import observation_size
from ua_env.rollouts.batch import advance_states
from ua_env.rollouts.controller_memory import ControllerMemory
from ua_env.rollouts.sampling import sample_models
from ua_env.scenarios.scenario import Scenario, load_scenario

__all__ = ["MPCPolicy", "MPCSettings"]



class MPCPolicy:
    """The receding-horizon controller as a policy: ``reset(scenario)``, then
    ``policy(observation, interval) -> PSC index`` once per switching interval.

    Keyword arguments: the fields of :class:`MPCSettings` (or ``settings=`` one), and

    Args:
        seed: seeds the search's generator at every :meth:`reset` (runs repeat exactly).
        virtual_force: the VSDM on (the paper's method) or off.

    After an episode, ``first_plan`` is the plan made at reset, ``plan`` the sequence
    as applied and planned so far, ``replan_seconds`` the wall time of each replanning and
    ``evaluations`` the candidates scored since reset (the first plan's included).
    """

    def __init__(
        self,
        settings: MPCSettings | None = None,
        *,
        seed: int = 0,
        virtual_force: bool = True,
        **fields,
    ):
        settings = MPCSettings.merged(settings, **fields)
        check_int("seed", seed, minimum=0)
        self.settings = settings
        self.seed = seed
        self.virtual_force = bool(virtual_force)
        self._first_cache: tuple[Any, np.ndarray, int] | None = None
        self._plants_cache: tuple[Any, ModelBatch | None] | None = None
        self._ensemble_cache: tuple[Any, ArmEnsemble | None] | None = None
        self.scenario: Scenario | None = None

    # -- the policy interface -----------------------------------------------------------

    def reset(self, scenario, initial=None) -> None:
        """Start an episode on ``scenario`` (the controller's nominal model: a name, path or
        Scenario): reseed, and make the first plan (or reuse it, same scenario and
        ``initial``). ``initial``: a sequence (K,) to warm-start the first plan from."""
        scenario = load_scenario(scenario)
        if self.settings.goal_margin >= scenario.goal_tolerance:
            raise ValueError(f"goal_margin ({self.settings.goal_margin} rad) must be below the "
                             f"scenario's goal_tolerance ({scenario.goal_tolerance} rad)")
        if self.settings.goal_margin + self.settings.goal_band >= scenario.goal_tolerance:
            room = scenario.goal_tolerance - self.settings.goal_margin
            raise ValueError(f"goal_band ({self.settings.goal_band} rad) must be below the "
                             f"goal_tolerance less goal_margin ({room} rad)")  # fmt: skip
        self.scenario = scenario
        late = self.settings.verify_delay
        self._late = late_scenario(scenario, late) if late else None
        self._cost_bound = model_for(scenario)[1].step_cost_bound
        self._trouble = scenario.n_steps * self._cost_bound  # the least a miss is charged
        self.plants = self._training_plants(scenario)
        self.ensemble = self._identification_ensemble(scenario)
        self._start_estimation()  # the first plan is made on equal weights
        self.rng = np.random.default_rng(self.seed)
        self.replan_seconds: list[float] = []
        key = (scenario, None if initial is None else tuple(int(g) for g in initial))
        if self._first_cache is not None and self._first_cache[0] == key:
            plan, evaluations = self._first_cache[1], self._first_cache[2]
        else:
            self.rng = np.random.default_rng([self.seed, 0])
            self.evaluations = 0
            self._goal_band = 0.0  # the first plan aims at the tolerance itself
            if self.settings.first_members:  # the first plan's cost: the members' mean
                self._on_members = self.ensemble.verify_members(self.settings.first_members)
            start = np.asarray(scenario.start, dtype=np.float64)
            p = self.n_controllers
            if initial is None:
                constants = np.repeat(np.arange(p)[:, None], scenario.n_intervals, axis=1)
                warm = constants[int(np.argmin(self.predicted_costs(start, 0, constants)))]
            else:
                warm = np.asarray(initial, dtype=np.int64)
                if warm.shape != (scenario.n_intervals,):
                    raise ValueError(
                        f"initial must be one sequence of K = {scenario.n_intervals} PSC "
                        f"indices, got shape {warm.shape}"
                    )
            # The constants count towards the first plan's budget.
            budget = max(1, self.settings.first_budget - self.evaluations)
            plan = self._search(start, 0, warm, budget)[0]
            self._on_members = None
            evaluations = self.evaluations
            self._first_cache = (key, plan.copy(), evaluations)
        # The episode's replans draw from their own stream, the same at every reset.
        self.rng = np.random.default_rng([self.seed, 1])
        self._goal_band = self.settings.goal_band
        self.first_plan = plan.copy()
        self.plan = plan.copy()
        self.evaluations = evaluations
        self.interval_rows = 0.0  # counted from the first replanning on

    def __call__(self, observation, interval: int) -> int:
        """The PSC to apply over switching interval ``interval``, replanned from the
        measured ``observation`` (``[q, qdot]`` or the env's observation vector)."""
        if self.scenario is None:
            raise RuntimeError("call reset(scenario) before the first interval")
        k = self.scenario.n_intervals
        interval = check_int("interval", interval, error=TypeError)
        if not 0 <= interval < k:
            raise ValueError(f"interval {interval} is outside 0 .. {k - 1} (K = {k})")
        state = self.measured_state(observation)
        began = time.perf_counter()  # the estimation counts as part of the replanning
        self._update_weights(state, interval)
        self._tell_controller(state, interval)
        state = self._identify(state, interval)  # with track_state, the estimated state
        if self.delays is not None:
            self._memory = self.delays.memory
        else:
            self._memory = self._remembered(interval, self.scenario, self._memory)
        if self._late is not None:
            self._late_memory = self._remembered(interval, self._late, self._late_memory)
        # The guard: a plan in hand that fails on a member is replanned on the members.
        self._on_members = self._endangered(state, interval)
        try:
            # In trouble, the search goes on: the guard fired, and the best rest found is
            # predicted to miss the goal or fail.
            rescue = (self.settings.rescue_budget, self._trouble)
            rest, cost, kept_cost = self._search(
                state, interval, self.plan[interval:], self.settings.replan_budget,
                rescue=rescue if self._on_members is not None else (0, math.inf),
            )
        finally:
            guarded, self._on_members = self._on_members is not None, None
        lost = self.settings.lost_rescue and not guarded and cost >= self._trouble
        if lost:  # the neighbours of a miss miss too: search again from other starts
            rest, cost = search_elsewhere(self._costs_from(state, interval),
                                          self.first_plan[interval:], (rest, cost),
                                          self.settings.rescue_budget, self.n_controllers,
                                          self.settings, self.rng)  # fmt: skip
        # Hysteresis: a new rest must beat the shifted plan by more than the noise does
        # (on the members, when the guard fired: then it needs no other check).
        if cost < kept_cost * (1.0 - self.settings.hysteresis) and (
            guarded or self._verified(state, interval, rest)
        ):
            self.plan[interval:] = rest
        self.guarded.append(guarded)
        self.lost.append(lost)
        self.replan_seconds.append(time.perf_counter() - began)
        self._last = (state, interval, int(self.plan[interval]))
        return int(self.plan[interval])

    def _verified(self, state, interval: int, rest) -> bool:
        """Whether a new ``rest`` passes the check on the filter's members (``verify``,
        and with ``verify_cost`` beats the shifted plan on them)."""
        kept = self.plan[interval:]
        if not self.settings.verify or self.identified is None or np.array_equal(rest, kept):
            return True
        backing = (kept, self._costs, self.settings.hysteresis)
        backing = backing if self.settings.verify_cost else None
        safe, work = self.ensemble.clears_on_members(
            state, interval, rest, self.settings.verify, self.settings.verify_margin,
            memory=self._memory, backing=backing, late=self._late_check(kept),
        )
        self.interval_rows += work
        return safe

    def _endangered(self, state, interval: int):
        """With ``guard``: None if the plan in hand clears the ``verify`` members (or there
        is no identified arm yet), else those members as the replanner's models: (their
        ModelBatch, their states or None)."""
        if not self.settings.guard or self.identified is None:
            return None
        safe, work = self.ensemble.clears_on_members(
            state, interval, self.plan[interval:], self.settings.verify,
            self.settings.verify_margin, memory=self._memory, goal=self.settings.guard_goal,
        )  # fmt: skip
        self.interval_rows += work
        return None if safe else self.ensemble.verify_members(self.settings.verify)

    def fork(self) -> MPCPolicy:
        """An independent controller at the start of the episode :meth:`reset` began: the
        same settings, first plan and training plants (shared, read only), its own plan,
        generator and timings; playing it is playing this policy after a fresh reset."""
        if self.scenario is None:
            raise RuntimeError("call reset(scenario) before fork()")
        twin = copy.copy(self)
        twin.plan = self.first_plan.copy()
        twin.rng = np.random.default_rng([self.seed, 1])
        twin.replan_seconds = []
        if self.ensemble is not None:
            twin.ensemble = self.ensemble.copy()
            twin.ensemble.reset()
        twin._start_estimation()
        return twin

    @property
    def n_controllers(self) -> int:
        return self.scenario.n_pscs

    def measured_state(self, observation) -> np.ndarray:
        """``[q, qdot]`` from a state (2n) or an env observation (9n + 1: sin q, cos q,
        angle errors, qdot, ...)."""
        obs = np.asarray(observation, dtype=np.float64).ravel()
        n = self.scenario.n_joints
        if obs.shape == (2 * n,):
            state = obs
        elif obs.shape == (observation_size(n),):
            state = np.concatenate([np.arctan2(obs[:n], obs[n : 2 * n]), obs[3 * n : 4 * n]])
        else:
            raise ValueError(
                f"observation must be a state [q, qdot] of {2 * n} numbers or an env "
                f"observation of {observation_size(n)}, got shape {obs.shape}"
            )
        if not np.all(np.isfinite(state)):
            raise ValueError(f"the measured state is not finite: {state.tolist()}")
        return state

    # -- the replanner ------------------------------------------------------------------

    def _training_plants(self, scenario: Scenario) -> ModelBatch | None:
        """The M training plants of ``scenario`` (None for M = 0), drawn once per scenario."""
        if self._plants_cache is not None and self._plants_cache[0] == scenario:
            return self._plants_cache[1]
        plants = None
        if self.settings.plants:
            # Sensor noise is left out: the prediction rolls each plant from the one
            # measured state, and a few noise draws would only add scatter to the costs.
            quiet = dataclasses.replace(scenario.uncertainty, q_noise=0.0, qd_noise=0.0)
            plants = sample_models(scenario, self.settings.plants, self.settings.plants_seed,
                                   uncertainty=quiet)  # fmt: skip
        self._plants_cache = (scenario, plants)
        return plants

    def _identification_ensemble(self, scenario: Scenario) -> ArmEnsemble | None:
        """The identification filter of ``scenario`` (None unless ``identify``), built once
        per scenario and reset to its prior members."""
        if self._ensemble_cache is None or self._ensemble_cache[0] != scenario:
            ensemble = None
            if self.settings.identify:
                ensemble = ArmEnsemble(scenario, self.settings.identify,
                                       self.settings.plants_seed,
                                       noise_scale=self.settings.identify_noise,
                                       track_state=self.settings.track_state,
                                       reforecast=self.settings.reforecast,
                                       reforecast_once=self.settings.reforecast_once,
                                       virtual_force=self.virtual_force)  # fmt: skip
            self._ensemble_cache = (scenario, ensemble)
        ensemble = self._ensemble_cache[1]
        if ensemble is not None:
            ensemble.reset()
        return ensemble

    def predicted_costs(self, state, interval: int, rests) -> np.ndarray:
        """The cost of each candidate rest (B, K - interval) from the measured ``state``
        at ``interval`` (see the module docstring): on the nominal model, on the identified
        arm (``identify``, once an interval has been measured), or the mean over the
        training plants (weighted by ``plant_weights``, equal unless ``estimation``).
        Counts them as evaluations."""
        if self.scenario is None:
            raise RuntimeError("call reset(scenario) before predicted_costs()")
        rests = np.asarray(rests, dtype=np.int64)
        self.evaluations += len(rests)
        plants = self.plants if self.identified is None else self.identified
        starts = None
        if self._on_members is not None:  # the guard fired: the verify members
            plants, starts = self._on_members
        m = 1 if plants is None else batch_rows(plants)
        rows = np.repeat(rests, m, axis=0)  # each rest once per plant, plants fastest
        models = None
        if plants is not None:
            models = take_rows(plants, np.tile(np.arange(m), len(rests)))
        if starts is not None:
            starts = np.tile(starts, (len(rests), 1))
        pred = predict_rests(self.scenario, state, interval, rows, models=models,
                             virtual_force=self.virtual_force, memory=self._memory,
                             starts=starts)  # fmt: skip
        self.interval_rows += pred.interval_rows(self.scenario, interval)
        cost = self._costs(pred).reshape(len(rests), m)
        if self._on_members is not None:
            return cost.mean(axis=1)
        if self.plants is None:  # the nominal model or the identified arm: one row per rest
            return cost[:, 0]
        return cost @ self.plant_weights

    def _costs(self, pred) -> np.ndarray:
        return rest_costs(self.scenario, pred, self._cost_bound, self.settings.margin,
                          self.settings.goal_margin, self._goal_band)  # fmt: skip

    def _start_estimation(self) -> None:
        """Equal weights on the training plants, no motion seen yet."""
        m = 1 if self.plants is None else batch_rows(self.plants)
        self._log_weights = np.zeros(m)
        self.plant_weights = np.full(m, 1.0 / m)
        self._last: tuple[np.ndarray, int, int] | None = None
        self.identified: ModelBatch | None = None  # the identified arm, once there is one
        self._on_members = None  # the guard's members while it replans on them
        self.guarded: list[bool] = []  # per interval: whether the guard fired
        self.lost: list[bool] = []  # per interval: whether the lost rescue searched
        self.interval_rows = 0.0
        # The digital controller's memory at the current interval's start, as the nominal
        # model remembers it (None: the start memory, or nothing to remember).
        self._memory: ControllerMemory | None = None
        self._late_memory: ControllerMemory | None = None  # the same, of the late controller
        # identify_delay: the controllers the arm may run, told from the motion.
        self.delays: ControllerCandidates | None = None
        if self.ensemble is not None:
            self.ensemble.set_controller(None)
            if self.settings.identify_delay:
                own = self.ensemble.template
                self.delays = ControllerCandidates(
                    self.scenario, self.settings.identify_delay,
                    (bool(own.sample_hold[0]), int(own.delay_steps[0])))  # fmt: skip

    def _remembered(self, interval: int, plant, memory) -> ControllerMemory | None:
        """The controller's memory at the start of ``interval``, as ``plant`` (the nominal
        scenario, or it under the late controller of ``verify_delay``) plays the last
        interval from its measured start with the PSC applied, from ``memory``, its memory
        at that start (None at
        interval 0, without memory, or without the last interval: then predictions hold
        the measured state, :func:`~optimizers.solvers.mpc.prediction.prediction_memory`)."""
        last = self._last
        if interval == 0 or last is None or last[1] != interval - 1:
            return None
        step = advance_states(plant, last[0][None, :], last[1], last[2],
                              virtual_force=self.virtual_force,
                              memory=prediction_memory(plant, last[0], memory, 1))
        if step.memory is not None:
            self.interval_rows += 1
        return step.memory

    def _tell_controller(self, measured: np.ndarray, interval: int) -> None:
        """With ``identify_delay``, before the filter's update: let the candidate controllers
        take in the last interval (:meth:`~optimizers.solvers.mpc.controller_delay.
        ControllerCandidates.tell`); the one in use then runs the filter's members (whose
        update forecasts with it, from its memory at that interval's start, ``_memory``)
        and the identified arm."""
        last = self._last
        if self.delays is None or interval == 0 or last is None or last[1] != interval - 1:
            return
        changed, self._memory = self.delays.tell(self.ensemble.mean_model(), last, measured,
                                                 self.virtual_force)  # fmt: skip
        self.interval_rows += len(self.delays.candidates)
        if changed:
            self.ensemble.set_controller(self.delays.in_use)
            self.identified = self.ensemble.mean_model()

    def _late_check(self, kept):
        """``late`` of :meth:`~optimizers.solvers.mpc.estimation.ArmEnsemble.clears_on_members`
        for a switch from the ``kept`` rest: (the delay in steps, the late controller's
        memory now, kept), or None without ``verify_delay``."""
        if self._late is None:
            return None
        steps = delay_in_steps("verify_delay", self.settings.verify_delay, self.scenario)
        return steps, self._late_memory, kept

    def _identify(self, state: np.ndarray, interval: int) -> np.ndarray:
        """Update the identification filter with the interval just measured, and take its
        identified arm as the replanner's model. Returns the state to plan from: the
        measured one, or with ``track_state`` the filter's estimate of it (at interval 0
        the scenario's start, where the arm starts)."""
        last, ensemble = self._last, self.ensemble
        if ensemble is None:
            return state
        tracking = self.settings.track_state
        if last is None or last[1] != interval - 1:
            if not tracking:
                return state
            return ensemble.begin(state, self.scenario.start if interval == 0 else None)
        ensemble.update(last[0], last[1], last[2], state, memory=self._memory)
        self.interval_rows += ensemble.update_rows
        self.identified = ensemble.mean_model()
        return ensemble.estimate.copy() if tracking else state

    def _update_weights(self, state: np.ndarray, interval: int) -> None:
        """Weigh the training plants by the motion measured since the last interval."""
        last, rate = self._last, self.settings.estimation
        if self.plants is None or rate == 0 or last is None or last[1] != interval - 1:
            return
        m, sigma = batch_rows(self.plants), sensor_sigma(self.scenario)
        step = advance_states(self.plants, np.repeat(last[0][None, :], m, axis=0), last[1],
                              last[2], virtual_force=self.virtual_force,
                              memory=prediction_memory(self.plants, last[0], self._memory, m))
        residual = (state[None, :] - step.state) / sigma
        # A plant on which the last interval failed cannot be the arm that completed it.
        log_likelihood = np.where(step.completed, -0.5 * np.sum(residual**2, axis=1), -np.inf)
        self._log_weights += rate * log_likelihood
        if not np.isfinite(self._log_weights).any():
            self._log_weights[:] = 0.0  # no plant explains the motion: back to the prior
        w = np.exp(self._log_weights - np.max(self._log_weights))
        self.plant_weights = w / w.sum()

    def _search(self, state, interval: int, warm, budget: int, rescue=(0, math.inf)):
        """``(rest, its cost, the cost of warm)``: the best rest found from ``warm`` with at
        most ``budget`` candidates (and ``rescue``, as for :func:`~optimizers.solvers.mpc.
        rest_search.search_rest`), each costed by :meth:`predicted_costs` from ``state``."""
        return search_rest(self._costs_from(state, interval), warm, budget,
                           self.n_controllers, self.settings, self.rng, rescue)  # fmt: skip

    def _costs_from(self, state, interval: int):
        """``batch -> costs``: :meth:`predicted_costs` from ``state`` at ``interval``."""
        return lambda batch: self.predicted_costs(state, interval, batch)
