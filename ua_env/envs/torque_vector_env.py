"""The torque env's native vector env: E episodes of motor torques in one compiled, parallel
step.

``gym.make_vec("UnderactuatedAvoidTorque-v0", num_envs=64)`` returns an
:class:`UnderactuatedAvoidTorqueVectorEnv`. Each sub-env behaves exactly like
:class:`~ua_env.envs.torque_env.UnderactuatedAvoidTorqueEnv` with the same arguments: the
same compiled :func:`~ua_env.envs.episode_rules.play_torques` advances every row, inside a
parallel loop over the rows (as the PSC vector engine, :mod:`ua_env.envs.episodes`, does
for PSCs); the test suite checks them step for step.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numba import prange

from ua_env.envs.episode_rules import RUNNING, play_torques
from ua_env.envs.safety import continuous_cost, step_cost
from ua_env.envs.torque_env import resolve_torque_task, saturated_torques, torque_spaces
from ua_env.io.checks import check_int
from ua_env.io.cost import MAX_SUB_ENVS, check_job_cost
from ua_env.physics.integrator import clearance_at, reported_clearance
from ua_env.physics.jit import allocating_kernel, parallel_kernel
from ua_env.physics.model import make_workspace
from ua_env.physics.model_batch import row_model, stack_models
from ua_env.physics.observation import observation_size, observe_into
from ua_env.physics.outcome import Outcome, final_errors, reaches_goal
from ua_env.physics.plant import load_memory, store_memory
from ua_env.physics.threads import parallel_rows
from ua_env.rollouts.batch import batch_workspace
from ua_env.scenarios.scenario import Scenario

__all__ = ["UnderactuatedAvoidTorqueVectorEnv"]

#: Label of each outcome value, indexed by value + 1 (RUNNING is -1).
_LABELS = np.array(["running"] + [o.label for o in Outcome], dtype=object)


# The parallel loop never holds a Model in a variable of its own (numba's parfor lowering
# cannot name the type there): these helpers take the one-row batch, as in
# ua_env.envs.episodes.


@allocating_kernel
def _play_row(batch, ws, x, steps, energy, min_clear, torques, n_steps, states, clearances,
              motors):  # fmt: skip
    """A row's control period, its motors' u_{k-1} (``motors``) read before it and written
    after it: the workspace is shared with the other rows. Given torques need no
    measurements (``states`` lends its empty rows for them)."""
    model = row_model(batch, 0)
    load_memory(model, ws, steps, states, motors)
    result = play_torques(model, ws, x, steps, energy, min_clear, torques, n_steps, states,
                          clearances)  # fmt: skip
    store_memory(model, ws, result[0], states, motors)
    return result


@allocating_kernel
def _observe_row(batch, ws, steps, x, out):
    model = row_model(batch, 0)
    observe_into(model, ws, steps * model.time_step, x, out)


@parallel_kernel
def _step_rows(batch, states, steps, energy, min_clear, outcome, score, motors, actions,
               active, control_steps, chunks, out_reward, out_terminated, out_energy,
               out_clear, out_obs):  # fmt: skip
    """One control period of every active row (``actions[e]`` held ``control_steps``
    integration steps) and its bookkeeping, then every row's observation, in one call."""
    rows = states.shape[0]
    m = actions.shape[1]
    for c in prange(chunks):
        ws = batch_workspace(batch)
        no_states = np.zeros((0, states.shape[1]))
        no_clear = np.zeros(0)
        torques = np.zeros((1, m))
        for e in range(c, rows, chunks):
            reward = 0.0
            terminated = False
            period_energy = 0.0
            clear = math.inf
            if active[e]:
                for a in range(m):
                    torques[0, a] = actions[e, a]
                (steps[e], energy[e], min_clear[e], _steps_run, period_energy, clear, reward,
                 ended, score[e]) = _play_row(
                    batch, ws, states[e], steps[e], energy[e], min_clear[e], torques,
                    control_steps, no_states, no_clear, motors[e],
                )  # fmt: skip
                if ended != RUNNING:
                    outcome[e] = ended
                    terminated = True
            out_reward[e] = reward
            out_terminated[e] = terminated
            out_energy[e] = period_energy
            out_clear[e] = clear
            _observe_row(batch, ws, steps[e], states[e], out_obs[e])


class UnderactuatedAvoidTorqueVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`~ua_env.envs.torque_env.UnderactuatedAvoidTorqueEnv`,
    stepped together.

    Autoreset follows Gymnasium's ``NEXT_STEP`` mode: the step after an episode ends resets
    that sub-env (its action is ignored) and returns the first observation of the new
    episode with reward 0 and both flags False. The episodes are deterministic, so
    ``seed`` only seeds ``np_random``.

    ``infos`` holds arrays over the sub-envs, each with its ``_key`` mask: ``energy``,
    ``total_energy``, ``min_clearance``, ``episode_min_clearance``, ``torque`` (E, m, what
    the motors delivered), ``outcome`` (labels), ``time``, ``steps``, ``cost`` and
    ``cost_continuous`` (this period's safety costs, :mod:`ua_env.envs.safety`; 0 on a
    reset), and ``score``, ``final_error``, ``is_success`` and ``episode_cost`` for the
    sub-envs whose episode ended in this step.

    Args:
        num_envs: number of sub-envs.
        scenario, control_steps, reward_scale: as for the scalar torque env.
        max_episode_steps: truncation after this many actions (None, the id's: the
            episodes end at the horizon by themselves).
        render_mode: only None is supported; render a scalar env instead.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 8,
        scenario: Scenario | str | Path | None = None,
        *,
        control_steps: int = 5,
        reward_scale: float = 1.0,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
    ):
        if render_mode is not None:
            raise ValueError(
                "the vector env does not render; make a scalar env with render_mode instead"
            )
        check_job_cost(  # before anything is built for them
            "make_vec", rows=num_envs, name="num_envs", unit="sub-envs", max_rows=MAX_SUB_ENVS
        )
        self.num_envs = check_int("num_envs", num_envs, minimum=1)
        self.scenario, self.model, self.control_steps, self.reward_scale = resolve_torque_task(
            scenario, control_steps, reward_scale
        )
        if max_episode_steps is not None:
            max_episode_steps = check_int("max_episode_steps", max_episode_steps, minimum=1)
        self.max_episode_steps = max_episode_steps
        self.single_observation_space, self.single_action_space = torque_spaces(
            self.scenario, self.model
        )
        self._obs_low = self.single_observation_space.low
        self._obs_high = self.single_observation_space.high
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.render_mode = None

        model, e = self.model, self.num_envs
        self._batch = stack_models([model])
        self._states = np.zeros((e, 2 * model.n))
        self._steps = np.zeros(e, dtype=np.int64)
        self._energy = np.zeros(e)
        self._min_clear = np.zeros(e)
        self._outcome = np.full(e, RUNNING, dtype=np.int64)
        self._score = np.zeros(e)
        self._periods = np.zeros(e, dtype=np.int64)
        self._motor = np.zeros((e, model.m))
        # Each row's u_{k-1} (the motors' response remembers it): the workspace is shared.
        self._motor_memory = np.zeros((e, model.m))
        self._episode_cost = np.zeros(e)
        self._obs = np.zeros((e, observation_size(model.n)))
        ws = make_workspace(model)
        self._start_clearance = float(reported_clearance(
            clearance_at(model, ws, 0.0, model.start.copy())
        ))  # fmt: skip
        self._start_obs = np.zeros(self._obs.shape[1])
        observe_into(model, ws, 0.0, model.start.copy(), self._start_obs)
        self._autoreset = np.zeros(e, dtype=bool)
        self._reset_called = False

    def _reset_rows(self, rows: np.ndarray) -> None:
        self._states[rows] = self.model.start
        self._steps[rows] = 0
        self._energy[rows] = 0.0
        self._min_clear[rows] = self._start_clearance
        self._outcome[rows] = RUNNING
        self._score[rows] = 0.0
        self._periods[rows] = 0
        self._motor[rows] = 0.0
        self._motor_memory[rows] = 0.0
        self._episode_cost[rows] = 0.0
        self._obs[rows] = self._start_obs

    def _observations(self) -> np.ndarray:
        return np.clip(self._obs.astype(np.float32), self._obs_low, self._obs_high)

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        """Reset every sub-env (the episodes are deterministic; no options)."""
        if isinstance(seed, list | tuple):
            seed = seed[0] if seed else None
        super().reset(seed=seed)
        if options:
            raise ValueError(f"the torque env takes no reset options, got {options!r}")
        self._reset_rows(np.ones(self.num_envs, dtype=bool))
        self._autoreset[:] = False
        self._reset_called = True
        zero = np.zeros(self.num_envs)
        ended = np.zeros(self.num_envs, dtype=bool)
        no_step = np.full(self.num_envs, np.inf)
        return self._observations(), self._infos(zero, self._min_clear, ended, no_step)

    def step(self, actions):
        """Advance every sub-env by one control period (NEXT_STEP autoreset)."""
        if not self._reset_called:
            raise RuntimeError("call reset() before step()")
        torques = saturated_torques(self.model, actions, (self.num_envs, self.model.m))
        restart = self._autoreset.copy()
        if restart.any():
            self._reset_rows(restart)
        active = ~restart
        self._motor[active] = torques[active]
        e = self.num_envs
        reward, terminated = np.zeros(e), np.zeros(e, dtype=bool)
        energy, clearance = np.zeros(e), np.zeros(e)
        with parallel_rows(e, "torque-vector-step") as chunks:
            _step_rows(self._batch, self._states, self._steps, self._energy, self._min_clear,
                       self._outcome, self._score, self._motor_memory, torques, active,
                       self.control_steps, chunks, reward, terminated, energy, clearance,
                       self._obs)  # fmt: skip
        self._periods[active] += 1
        truncated = np.zeros(e, dtype=bool)
        if self.max_episode_steps is not None:
            truncated = active & ~terminated & (self._periods >= self.max_episode_steps)
        self._autoreset = terminated | truncated
        # the kernel leaves inf on the rows that reset (no period ran): their cost is 0
        infos = self._infos(energy, np.where(restart, self._min_clear, clearance), terminated,
                            clearance)  # fmt: skip
        return self._observations(), reward * self.reward_scale, terminated, truncated, infos

    def _infos(self, energy, clearance, ended, step_clearance) -> dict:
        """The infos of a period whose rows' least clearance was ``step_clearance`` (inf: no
        period ran); the period's costs are added to the episodes' totals here."""
        all_envs = np.ones(self.num_envs, dtype=bool)
        d_r = self.model.danger_distance
        cost = step_cost(step_clearance, d_r)
        self._episode_cost += cost
        infos = {
            "energy": np.asarray(energy, dtype=np.float64).copy(),
            "total_energy": self._energy.copy(),
            "min_clearance": np.asarray(clearance, dtype=np.float64).copy(),
            "episode_min_clearance": self._min_clear.copy(),
            "torque": self._motor.copy(),
            "outcome": _LABELS[self._outcome + 1],
            "time": self._steps * self.model.time_step,
            "steps": self._steps.copy(),
            "cost": cost,
            "cost_continuous": continuous_cost(step_clearance, d_r),
        }
        infos.update({f"_{key}": all_envs for key in list(infos)})
        if ended.any():
            errors = final_errors(self._states, self.model.goal, self.model.n)
            infos["score"] = np.where(ended, self._score, 0.0)
            infos["final_error"] = np.where(ended, errors, 0.0)
            infos["is_success"] = ended & reaches_goal(
                self._outcome, errors, self.model.goal_tolerance
            )
            infos["episode_cost"] = np.where(ended, self._episode_cost, 0.0)
            for key in ("score", "final_error", "is_success", "episode_cost"):
                infos[f"_{key}"] = ended.copy()
        return infos
