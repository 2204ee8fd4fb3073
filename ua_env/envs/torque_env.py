"""The torque env: command the physical arm's motors directly, one control period at a time."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ua_env.envs.episode_rules import play_torques
from ua_env.envs.single_env import SingleArmEnv
from ua_env.io.checks import check_int
from ua_env.physics.integrator import clearance_at, reported_clearance
from ua_env.physics.model import Model, model_for
from ua_env.physics.observation import observation_bounds, observe_into
from ua_env.physics.outcome import check_reward_scale
from ua_env.scenarios.scenario import Scenario, load_scenario
from ua_env.scenarios.torque_task import torque_task_scenario

__all__ = [
    "UnderactuatedAvoidTorqueEnv",
    "resolve_torque_task",
    "saturated_torques",
    "torque_spaces",
]


def resolve_torque_task(
    scenario: Scenario | str | Path | None, control_steps: int, reward_scale: float
) -> tuple[Scenario, Model, int, float]:
    """The torque env's arguments checked (one-line ``ValueError``s naming the problem):
    the scenario on the physical plant (default the torque task's), its compiled model,
    the control period in integration steps and the reward scale. The scalar and the
    vector torque env both take their arguments through this."""
    scenario = torque_task_scenario() if scenario is None else load_scenario(scenario)
    if not scenario.limits.torque:
        raise ValueError(
            f"the torque env needs motor limits: scenario {scenario.name!r} has no "
            "[limits] torque"
        )
    scenario, model = model_for(scenario.with_plant("physical"))
    control_steps = check_int("control_steps", control_steps, minimum=1)
    if model.n_steps % control_steps:
        raise ValueError(
            f"control_steps must divide the scenario's {model.n_steps} integration "
            f"steps, got {control_steps}"
        )
    return scenario, model, control_steps, check_reward_scale(reward_scale)


def torque_spaces(scenario: Scenario, model: Model) -> tuple[spaces.Box, spaces.Box]:
    """(observation space, action space) of the torque env on ``scenario``: the PSC env's
    observation box, and the motor torques bounded by the scenario's ``[limits] torque``."""
    low, high = observation_bounds(scenario, model)
    limits = np.asarray(scenario.limits.torque, dtype=np.float32)
    return spaces.Box(low, high, dtype=np.float32), spaces.Box(-limits, limits, dtype=np.float32)


def saturated_torques(model: Model, actions, shape: tuple[int, ...]) -> np.ndarray:
    """``actions`` as float64 motor torques of ``shape`` (its last axis the m motors),
    saturated at the model's limits, as the motors deliver them; a non-finite entry or
    another shape is a one-line ``ValueError``."""
    tau = np.asarray(actions, dtype=np.float64)
    if tau.shape != shape or not np.all(np.isfinite(tau)):
        raise ValueError(
            f"an action is {model.m} finite motor torques [N m] per env, expected shape "
            f"{shape}, got {tau.shape}"
        )
    return np.clip(tau, -model.torque_limit, model.torque_limit)


class UnderactuatedAvoidTorqueEnv(SingleArmEnv, gym.Env):
    """Collision-free rest-to-rest motion of an underactuated arm by its motor torques.

    ## Description

    The task of :class:`~ua_env.envs.env.UnderactuatedAvoidEnv`, on the *physical plant*
    (docs/robustness.md), without the PSCs: the agent commands the motors of the actuated
    joints itself. Nothing acts on a passive joint, and there is no virtual force: the
    arm moves as :func:`ua_env.simulate_torques` replays torques, one control period at a
    time. The default scenario is the paper's on the physical plant with the motor limits
    of :mod:`ua_env.scenarios.torque_task` (1.288 and 0.421 N m: the largest torques the
    robust PSC plan uses; docs/trajopt.md solves the same task by optimal control).

    ## Action Space

    ``Box(-limits, limits, shape=(m,), dtype=float32)``: the motor torques [N m] of the
    actuated joints (``arm.active`` order), held for the next ``control_steps``
    integration steps (all their RK4 stages). The bounds are the scenario's ``[limits]
    torque``, which this env requires. A torque beyond its bound *saturates* at it, as
    the physical plant's motors do (``info["torque"]`` reports what the motors
    delivered); a non-finite action or one of another shape is a ``ValueError``.

    ## Observation Space

    That of :class:`~ua_env.envs.env.UnderactuatedAvoidEnv` (``9 n + 1`` entries: the
    angles' sines and cosines, the angle errors, the rates, the time left and each link's
    nearest obstacle), from the true state, clipped to the same box.

    ## Rewards

    As :class:`~ua_env.envs.env.UnderactuatedAvoidEnv`: ``-reward_scale`` times the
    period's step costs of eq. (21), plus the failure or goal-miss penalty on the last
    step (the rules of :mod:`ua_env.envs.episode_rules`), so the undiscounted return is
    ``-reward_scale * score`` and exactly ``-E`` for an episode that reaches the goal.

    ## Starting State

    The scenario's start state (the paper: all zero). The env is deterministic.

    ## Episode End

    * Termination, outcome "completed": the horizon ran (``N / control_steps`` steps; the
      goal reached or not, ``info["is_success"]`` says which).
    * Termination, outcome "collision": a link touched an obstacle.
    * Termination, outcome "diverged": non-finite state or speed/angle error past the
      limits. (No "singular": no PSC is active.)
    * The env ends its own episodes at the horizon, so the id has no ``TimeLimit``.

    ``gym.make_vec`` on the id returns the native vector env,
    :class:`~ua_env.envs.torque_vector_env.UnderactuatedAvoidTorqueVectorEnv`.

    ## Info

    ``energy`` (this period's cost), ``total_energy``, ``min_clearance`` (this period, m),
    ``episode_min_clearance``, ``torque`` (the torques the motors delivered, shape (m,),
    N m), ``outcome`` ("running" until the end), ``time`` (s), ``steps`` (integration
    steps so far), ``cost`` and ``cost_continuous`` (this period's safety costs against
    the scenario's dangerous zone d_r, as the PSC env's), and at the end ``score``,
    ``final_error`` (``max_i |q_i - q_d,i|``, rad), ``episode_cost`` and ``is_success``:
    the episode completed within the scenario's ``goal_tolerance`` of the goal.

    ## Arguments

    ``scenario``: a built-in name, a TOML path or a
    :class:`~ua_env.scenarios.scenario.Scenario`, run on the physical plant (a paper-plant
    scenario is moved onto it); it must set ``[limits] torque`` (else ``ValueError``).
    Default: :func:`~ua_env.scenarios.torque_task.torque_task_scenario`.
    ``control_steps``: the integration steps each action is held, a divisor of the
    scenario's N (default 5, 0.05 s on the paper scenario: 200 actions per episode).
    ``reward_scale``: multiplies every reward (default 1.0). ``render_mode``:
    ``"rgb_array"`` or ``"human"`` (pygame, imported on the first frame).

    ## Version History

    * v0: first release.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(
        self,
        scenario: Scenario | str | Path | None = None,
        *,
        control_steps: int = 5,
        reward_scale: float = 1.0,
        render_mode: str | None = None,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        self.scenario, self.model, self.control_steps, self.reward_scale = resolve_torque_task(
            scenario, control_steps, reward_scale
        )
        model = self.model
        self.render_mode = render_mode

        self.observation_space, self.action_space = torque_spaces(self.scenario, model)
        self._obs_low, self._obs_high = self.observation_space.low, self.observation_space.high

        self._allocate_episode(model)
        self._motor = np.zeros((1, model.m))  # the period's torques, as drive() reads them

    def _observation(self) -> np.ndarray:
        t = self._steps * self.model.time_step
        observe_into(self.model, self._ws, t, self._state, self._obs64)
        return np.clip(self._obs64.astype(np.float32), self._obs_low, self._obs_high)

    def _info(self, energy: float, clearance: float) -> dict:
        return {
            "energy": energy,
            "total_energy": self._energy,
            "min_clearance": clearance,
            "episode_min_clearance": self._min_clearance,
            "torque": self._motor[0].copy(),
            "outcome": "running" if self._outcome is None else self._outcome.label,
            "time": self._steps * self.model.time_step,
            "steps": self._steps,
        }

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Return the arm to the scenario's start state (no options)."""
        super().reset(seed=seed)
        if options:
            raise ValueError(f"the torque env takes no reset options, got {options!r}")
        model = self.model
        self._state[:] = model.start
        self._steps = 0
        self._energy = 0.0
        self._motor[:] = 0.0
        clear = clearance_at(model, self._ws, 0.0, self._state)
        self._min_clearance = float(reported_clearance(clear))
        self._states[0] = self._state
        self._clearances[0] = clear
        self._outcome = None
        self._needs_reset = False
        return self._observation(), self._start_costs(self._info(0.0, self._min_clearance))

    def step(self, action):
        """Hold the motor torques ``action`` for ``control_steps`` integration steps."""
        if self._needs_reset:
            if self._outcome is None:
                raise RuntimeError("call reset() before step()")
            raise RuntimeError(
                f"the episode has ended (outcome {self._outcome.label!r}); call reset() first"
            )
        self._motor[0] = saturated_torques(self.model, action, (self.model.m,))
        (self._steps, self._energy, self._min_clearance, _, energy, clearance, reward,
         outcome, score) = play_torques(
            self.model, self._ws, self._state, self._steps, self._energy, self._min_clearance,
            self._motor, self.control_steps, self._states, self._clearances,
        )  # fmt: skip
        return self._end_step(outcome, score, reward, lambda: self._info(energy, clearance))

