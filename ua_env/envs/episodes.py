"""Many episodes stepped together: the bookkeeping under both vector envs.

:class:`EpisodeBatch` holds E episodes as arrays, each on its own row of a per-row model
batch (:mod:`ua_env.physics.model_batch`; one scenario for all, a random layout per
row, or a random true plant per row), and advances all of them by one switching interval
in a single compiled, parallel call to the same :func:`ua_env.physics.integrator.advance`
that the scalar env runs. It knows nothing of autoreset conventions:
:class:`ua_env.envs.vector_env.UnderactuatedAvoidVectorEnv` (Gymnasium) and
:class:`ua_env.envs.sb3_vec_env.UnderactuatedAvoidVecEnv` (Stable-Baselines3) put theirs on top.

Rewards follow the scalar env exactly: ``-(interval energy)``, and on a failure also
``-failure_penalty(...)`` (:mod:`ua_env.physics.outcome`), times ``reward_scale``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from numba import prange

from ua_env.envs.episode_rules import RUNNING, play_interval_inline
from ua_env.envs.plant_draws import draw_plant_seed, plant_model
from ua_env.envs.settings import EnvSettings
from ua_env.io.checks import check_int
from ua_env.io.pscs import check_pscs
from ua_env.physics.integrator import (
    admissible_into,
    clearance_at,
    reported_clearance,
)
from ua_env.physics.jit import allocating_kernel, parallel_kernel
from ua_env.physics.model import Model, compile_obstacles, make_workspace, model_for
from ua_env.physics.model_batch import row_model, set_row, set_row_obstacles, stack_models
from ua_env.physics.observation import observation_bounds, observation_size, observe_into
from ua_env.physics.outcome import (
    Outcome,
    final_errors,
    goal_error,
    penalised_score,
    reaches_goal,
)
from ua_env.physics.plant import load_memory, measured_state, store_memory
from ua_env.physics.threads import parallel_rows
from ua_env.rollouts.batch import batch_workspace
from ua_env.scenarios.layouts import LayoutSettings, random_layout
from ua_env.scenarios.plant import max_delay_steps
from ua_env.scenarios.scenario import Scenario

__all__ = ["RUNNING", "EpisodeBatch", "attach_episodes"]

#: Label of each ``EpisodeBatch.outcome`` value, indexed by value + 1.
_LABELS = np.array(["running"] + [o.label for o in Outcome], dtype=object)


# The parallel loop never holds a Model in a variable of its own (numba's parfor lowering
# cannot name the type there): these helpers take the batch and a row, as in
# ua_env.rollouts.batch.


@allocating_kernel
def _play_row(batch, e, ws, x, steps, energy, min_clear, psc, virtual_force, states,
              clearances, torques, memory, motors):  # fmt: skip
    """Row ``e``'s interval, its controller memory (``memory``, ``motors``: the row's
    measurements and u_{k-1}, :mod:`ua_env.rollouts.controller_memory`) read before it and
    written after it: the workspace is shared with the other rows."""
    model = row_model(batch, e)
    load_memory(model, ws, steps, memory, motors)
    result = play_interval_inline(model, ws, x, steps, energy, min_clear, psc, virtual_force,
                                  states, clearances, torques)  # fmt: skip
    store_memory(model, ws, result[0], memory, motors)
    return result


@allocating_kernel
def _finish_row(batch, e, ws, x, steps, energy, outcome, out_obs, out_mask):
    """Observation and action mask of row ``e``'s state into the outputs; returns its score."""
    model = row_model(batch, e)
    t = steps * model.time_step
    observe_into(model, ws, t, x, out_obs)
    admissible_into(model, ws, t, x, out_mask)
    # A running episode's score is its energy so far (no goal to judge yet).
    final_error = goal_error(x, model.goal, model.n) if outcome == 0 else 0.0
    return penalised_score(energy, max(outcome, 0), steps, model.n_steps, model.step_cost_bound,
                           final_error, model.goal_tolerance)  # fmt: skip


@parallel_kernel
def _step_rows(batch, states, steps, intervals, energy, min_clear, outcome, memory, motors,
               actions, active, virtual_force, max_episode_steps, chunks, out_reward,
               out_terminated, out_truncated, out_energy, out_clear, out_score, out_obs,
               out_masks):  # fmt: skip
    """One interval of every active row, each on its own model row, and all of its
    bookkeeping, in one parallel call.

    Updates the episode arrays (``steps`` .. ``motors``) of the active rows and fills the
    per-row outputs of :meth:`EpisodeBatch.step`, the score of every row so far, and the
    observation and the action mask of every row's new state (reset rows included).
    ``max_episode_steps`` 0 means no time limit.
    """
    rows = states.shape[0]
    for c in prange(chunks):
        ws = batch_workspace(batch)
        no_states = np.zeros((0, 2 * batch.n[0]))
        no_clear = np.zeros(0)
        no_torque = np.zeros((0, batch.m[0]))
        for e in range(c, rows, chunks):
            reward = 0.0
            terminated = truncated = False
            interval_energy = 0.0
            clear = math.inf
            if active[e]:
                (steps[e], energy[e], min_clear[e], _steps_run, interval_energy, clear, reward,
                 ended, _score) = _play_row(
                    batch, e, ws, states[e], steps[e], energy[e], min_clear[e], actions[e],
                    virtual_force, no_states, no_clear, no_torque, memory[e], motors[e],
                )  # fmt: skip
                intervals[e] += 1
                if ended != RUNNING:
                    outcome[e] = ended
                    terminated = True
                # as gym.make's TimeLimit: the limit fires on its step even if the episode ended
                truncated = max_episode_steps > 0 and intervals[e] >= max_episode_steps
            out_reward[e] = reward
            out_terminated[e] = terminated
            out_truncated[e] = truncated
            out_energy[e] = interval_energy
            out_clear[e] = clear
            out_score[e] = _finish_row(
                batch, e, ws, states[e], steps[e], energy[e], outcome[e], out_obs[e],
                out_masks[e],
            )  # fmt: skip


@allocating_kernel
def _refresh_rows(batch, states, steps, energy, outcome, out_obs, out_masks, out_scores):
    ws = batch_workspace(batch)
    for e in range(states.shape[0]):
        out_scores[e] = _finish_row(
            batch, e, ws, states[e], steps[e], energy[e], outcome[e], out_obs[e], out_masks[e]
        )


@allocating_kernel
def _start_clearance(batch, e):
    model = row_model(batch, e)
    return reported_clearance(clearance_at(model, make_workspace(model), 0.0, model.start.copy()))


class EpisodeBatch:
    """E episodes, each on its own model row, advanced one switching interval per :meth:`step`.

    The rows start as E copies of one scenario. With ``random_layouts`` every :meth:`reset`
    of a row first draws a new obstacle layout of that scenario for it, from the row's own
    generator (:meth:`seed`), exactly as :class:`ua_env.envs.env.UnderactuatedAvoidEnv`
    with ``random_layouts=True`` draws from its ``np_random``: row e seeded with s draws the
    layouts of a scalar env reset with ``seed=s``. The rows share their structure (arm, time
    grid) and the observation box of the base scenario; the obstacles sit in
    ``layout_settings.max_obstacles`` slots per row (docs/batch.md, per-row models).

    With ``random_plants`` every reset of a row draws a new true plant for it instead
    (:mod:`ua_env.envs.plant_draws`), from the row's generator as the scalar env draws from
    its ``np_random``, and the observations and masks are those of the measured states.

    The rows share one workspace per thread, so a digital controller's memory (a delay or
    a torque response, docs/robustness.md) lives in per-row arrays, ``memory`` and
    ``motors``, that the parallel step reads before a row's interval and writes after it,
    and :meth:`reset` clears: each row plays what a scalar env plays, to the last bit.

    Args:
        scenario: the (base) scenario.
        model: its compiled model (:func:`ua_env.physics.model.model_for`).
        num_envs: the number of episodes, E.
        virtual_force: VSDM on (default) or off.
        max_episode_steps: truncate episodes after this many intervals (None: only the
            scenario's own end after K intervals).
        random_layouts, layout_settings, random_plants: as for the scalar env (the
            arguments already checked).
    """

    def __init__(
        self,
        scenario: Scenario,
        model: Model,
        num_envs: int,
        *,
        virtual_force: bool = True,
        max_episode_steps: int | None = None,
        random_layouts: bool = False,
        layout_settings: LayoutSettings | None = None,
        random_plants: bool = False,
    ):
        num_envs = check_int("num_envs", num_envs, minimum=1)
        if max_episode_steps is not None:
            max_episode_steps = check_int("max_episode_steps", max_episode_steps, minimum=1)
        self.scenario = scenario
        self.model = model
        self.num_envs = num_envs
        self.virtual_force = bool(virtual_force)
        self.max_episode_steps = max_episode_steps
        self.random_layouts = bool(random_layouts)
        self.layout_settings = layout_settings or LayoutSettings()
        self.random_plants = bool(random_plants)
        #: each row's current plant seed with ``random_plants`` (else None)
        self.plant_seeds: list[int | None] = [None] * num_envs
        self.n_controllers = int(model.psc_controlled.shape[0])
        self.obs_low, self.obs_high = observation_bounds(scenario, model)
        capacity = int(model.obstacle_shape.shape[0])
        if self.random_layouts:
            capacity = max(capacity, self.layout_settings.max_obstacles)
        #: one model row per episode (:mod:`ua_env.physics.model_batch`)
        self.models = stack_models([model] * num_envs, capacity=capacity)
        #: each row's current scenario (its layout, with ``random_layouts``)
        self.scenarios = [scenario] * num_envs
        # Rows whose fields other than the obstacles are the base model's: a layout drawn
        # for one writes its obstacles only (set_scenario may have put another arm there).
        self._on_base = np.ones(num_envs, dtype=bool)
        self._rngs: list[np.random.Generator | None] = [None] * num_envs
        # Layouts queued for a row's next reset, played instead of a draw (queue_layout).
        self._queued: dict[int, Scenario] = {}
        n2 = 2 * model.n
        self.states = self.models.start.copy()
        self.steps = np.zeros(num_envs, dtype=np.int64)
        self.intervals = np.zeros(num_envs, dtype=np.int64)
        self.energy = np.zeros(num_envs)
        self.min_clearance = np.full(num_envs, np.inf)
        self.outcome = np.full(num_envs, RUNNING, dtype=np.int64)
        #: each row's digital controller memory, as in
        #: :class:`~ua_env.rollouts.controller_memory.ControllerMemory`: the last D
        #: measurements (E, D, 2n), D the longest delay any row may get, and u_{k-1} (E, m)
        self.memory = np.zeros((num_envs, max_delay_steps(scenario), n2))
        self.motors = np.zeros((num_envs, model.m))
        self._obs64 = np.zeros((num_envs, observation_size(model.n)))
        self._masks = np.zeros((num_envs, self.n_controllers), dtype=np.bool_)
        self._scores = np.zeros(num_envs)
        # True while _obs64, _masks and _scores hold the current states' values (step()
        # computes them in its parallel call; reset() makes them stale).
        self._fresh = False
        self._start_clearance = np.full(num_envs, _start_clearance(self.models, 0))
        assert self.states.shape == (num_envs, n2)

    @classmethod
    def for_scenario(
        cls,
        scenario: Scenario | str | Path,
        num_envs: int,
        *,
        virtual_force: bool = True,
        max_episode_steps: int | None = None,
        random_layouts: bool = False,
        layout_settings: LayoutSettings | None = None,
        random_plants: bool = False,
    ) -> EpisodeBatch:
        """The batch for a scenario given by name, path or object (compiled and cached)."""
        scenario, model = model_for(scenario)
        return cls(
            scenario,
            model,
            num_envs,
            virtual_force=virtual_force,
            max_episode_steps=max_episode_steps,
            random_layouts=random_layouts,
            layout_settings=layout_settings,
            random_plants=random_plants,
        )

    def seed(self, seeds) -> None:
        """Seed the layout (or plant) generator of every row: ``seeds[e]`` as
        ``reset(seed=...)`` seeds a scalar env's ``np_random`` (None: fresh entropy)."""
        for e, s in enumerate(seeds):
            self._rngs[e], _ = seeding.np_random(s)

    def set_scenario(self, e: int, scenario: Scenario | str | Path) -> None:
        """Run row ``e`` on ``scenario`` from its next reset on (same structure as the base:
        :class:`~ua_env.physics.model_batch.StructureError` otherwise)."""
        scenario, model = model_for(scenario)
        set_row(self.models, e, model)
        self.scenarios[e] = scenario
        self._on_base[e] = False
        self._start_clearance[e] = _start_clearance(self.models, e)

    def _rng(self, e: int) -> np.random.Generator:
        if self._rngs[e] is None:
            self._rngs[e], _ = seeding.np_random(None)
        return self._rngs[e]

    def queue_layout(self, e: int, scenario: Scenario) -> None:
        """Play ``scenario`` at row ``e``'s next reset instead of drawing a layout; that
        reset draws nothing from the row's stream. For a trainer that replays layouts
        (:mod:`optimizers.ppo.layout_replay`); with ``random_layouts`` only."""
        if not self.random_layouts:
            raise ValueError("queue_layout needs random_layouts=True")
        self._queued[int(e)] = scenario

    def _draw_layout(self, e: int) -> None:
        queued = self._queued.pop(e, None)
        if queued is not None:
            self.set_scenario(e, queued)
            return
        base = self.scenario
        # the scalar env's draw (UnderactuatedAvoidEnv._draw_layout), from row e's stream
        layout = random_layout(base, self._rng(e), name=f"{base.name}-random",
                               settings=self.layout_settings)  # fmt: skip
        # The row then equals set_scenario(e, layout), without compiling the whole model:
        # a layout differs from the base in its obstacles only.
        if not self._on_base[e]:
            set_row(self.models, e, self.model)
            self._on_base[e] = True
        set_row_obstacles(self.models, e, compile_obstacles(layout.obstacles))
        self.scenarios[e] = layout
        self._start_clearance[e] = _start_clearance(self.models, e)

    def _draw_plant(self, e: int) -> None:
        # the scalar env's draw (UnderactuatedAvoidEnv._draw_plant), from row e's stream
        seed = draw_plant_seed(self._rng(e))
        _, model = plant_model(self.scenario, seed)
        set_row(self.models, e, model)
        self.plant_seeds[e] = seed
        self._start_clearance[e] = _start_clearance(self.models, e)

    def reset(self, rows: np.ndarray | None = None) -> None:
        """Put the episodes in ``rows`` (a bool mask; all if None) back at the start, each on
        a new layout with ``random_layouts``, on a new true plant with ``random_plants``."""
        rows = np.ones(self.num_envs, dtype=bool) if rows is None else rows
        if self.random_layouts:
            for e in np.flatnonzero(rows):
                self._draw_layout(int(e))
        if self.random_plants:
            for e in np.flatnonzero(rows):
                self._draw_plant(int(e))
        self.states[rows] = self.models.start[rows]
        self.steps[rows] = 0
        self.intervals[rows] = 0
        self.energy[rows] = 0.0
        self.outcome[rows] = RUNNING
        self.min_clearance[rows] = self._start_clearance[rows]
        self.memory[rows] = 0.0  # the start memory (step 0 reads none of it)
        self.motors[rows] = 0.0
        self._fresh = False

    def check_actions(self, actions) -> np.ndarray:
        """Validate a batch of actions: shape (E,), integer, each in 0 .. P-1 (the contract
        of :mod:`ua_env.io.pscs`)."""
        return check_pscs(
            actions, self.n_controllers, name="actions", shape=(self.num_envs,),
            meaning=", one per env",
        )  # fmt: skip

    def step(self, actions: np.ndarray, active: np.ndarray) -> dict[str, np.ndarray]:
        """Advance the ``active`` episodes (bool mask) by one interval with ``actions``.

        Returns per-env arrays: ``reward`` (unscaled), ``terminated``, ``truncated``,
        ``energy`` (this interval) and ``min_clearance`` (this interval). Inactive rows get
        zeros and False (and clearance inf).
        """
        rows = self.num_envs
        longest = int(self.models.delay_steps.max())
        if longest > self.memory.shape[1]:  # set_scenario gave a row a longer delay
            wider = np.zeros((rows, longest, self.memory.shape[2]))
            wider[:, : self.memory.shape[1]] = self.memory
            self.memory = wider
        result = {
            "reward": np.zeros(rows),
            "terminated": np.zeros(rows, dtype=bool),
            "truncated": np.zeros(rows, dtype=bool),
            "energy": np.zeros(rows),
            "min_clearance": np.zeros(rows),
        }
        with parallel_rows(rows, "vector-step") as chunks:
            _step_rows(
                self.models, self.states, self.steps, self.intervals, self.energy,
                self.min_clearance, self.outcome, self.memory, self.motors, actions, active,
                self.virtual_force, self.max_episode_steps or 0, chunks, result["reward"],
                result["terminated"], result["truncated"], result["energy"],
                result["min_clearance"], self._scores, self._obs64, self._masks,
            )  # fmt: skip
        # With random plants the step computed them from the true states; the controller
        # sees the measured ones.
        self._fresh = not self.random_plants
        return result

    def sensed_states(self) -> np.ndarray:
        """(E, 2n) the states the controllers see: the true ones, or with random plants the
        measured ones (plus each row's measurement noise of its current step)."""
        if not self.random_plants:
            return self.states
        m = self.models
        return np.array([
            measured_state(self.states[e], self.steps[e], m.q_noise[e], m.qd_noise[e],
                           m.noise_seed[e])
            for e in range(self.num_envs)
        ])  # fmt: skip

    def _refresh(self) -> None:
        """Recompute the observations, masks and scores after a reset (and with random
        plants after every step)."""
        if not self._fresh:
            _refresh_rows(self.models, self.sensed_states(), self.steps, self.energy,
                          self.outcome, self._obs64, self._masks, self._scores)  # fmt: skip
            self._fresh = True

    def observations(self) -> np.ndarray:
        """(E, 9n+1) float32 observations of the current states, clipped to the box."""
        self._refresh()
        return np.clip(self._obs64.astype(np.float32), self.obs_low, self.obs_high)

    def action_masks(self) -> np.ndarray:
        """(E, P) bool: the PSCs admissible at each env's current state."""
        self._refresh()
        return self._masks.copy()

    def scores(self) -> np.ndarray:
        """(E,) penalised score of each env's episode so far (a running one counts as
        completed)."""
        self._refresh()
        return self._scores.copy()

    def score(self, e: int) -> float:
        """Penalised score of env ``e``'s episode so far (a running one counts as completed)."""
        self._refresh()
        return float(self._scores[e])

    def outcome_labels(self) -> np.ndarray:
        """(E,) labels: "running", or the Outcome label of an ended episode."""
        return _LABELS[self.outcome + 1]

    def final_errors(self) -> np.ndarray:
        """(E,) ``max_i |q_i - q_d,i|`` of each env's current state [rad]."""
        return final_errors(self.states, self.models.goal, int(self.models.n[0]))

    def reached_goal(self) -> np.ndarray:
        """(E,) bool: the episodes that ended completed within their goal tolerance (the
        envs' ``info["is_success"]``; docs/outcomes.md)."""
        return reaches_goal(self.outcome, self.final_errors(), self.models.goal_tolerance)


def attach_episodes(
    env, num_envs: int, settings: EnvSettings, max_episode_steps: int | None = None
) -> tuple[spaces.Box, spaces.Discrete]:
    """The constructor setup both vector envs share: give ``env`` its ``episodes`` (an
    :class:`EpisodeBatch` of ``num_envs`` episodes of ``settings``, checked as the scalar
    env checks them), ``scenario`` (the base) and ``reward_scale``, and return one
    sub-env's observation and action spaces."""
    settings, model = settings.resolve()
    env.reward_scale = settings.reward_scale
    env.episodes = EpisodeBatch(
        settings.scenario, model, num_envs, virtual_force=settings.virtual_force,
        max_episode_steps=max_episode_steps, random_layouts=settings.random_layouts,
        layout_settings=settings.layout_settings, random_plants=settings.random_plants,
    )  # fmt: skip
    env.scenario = env.episodes.scenario
    low, high = env.episodes.obs_low, env.episodes.obs_high
    return spaces.Box(low, high, dtype=np.float32), spaces.Discrete(env.episodes.n_controllers)
