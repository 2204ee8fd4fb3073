"""What the two single-arm envs share beyond their rules: the end of a step (outcome, the
step's safety cost, the last step's ``info``, reset needed), drawing the episode, closing
the window, pickling without it, and saying how the episode ended.

:class:`~ua_env.envs.env.UnderactuatedAvoidEnv` (a PSC per interval) and
:class:`~ua_env.envs.torque_env.UnderactuatedAvoidTorqueEnv` (motor torques) both keep
``scenario``, ``model``, ``render_mode``, ``metadata["render_fps"]``, the states so far
(``trajectory``), the steps run (``_steps``), the outcome (``_outcome``, None while the
episode runs) and a renderer made on the first :meth:`render` (``_renderer``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import gymnasium as gym
import numpy as np

from ua_env.envs.episode_rules import RUNNING
from ua_env.envs.safety import continuous_cost, step_cost
from ua_env.physics.model import sized_workspace
from ua_env.physics.observation import observation_size
from ua_env.physics.outcome import Outcome, final_errors, reaches_goal
from ua_env.scenarios.plant import max_delay_steps

__all__ = ["SingleArmEnv"]


class SingleArmEnv:
    """Mixin of :class:`gymnasium.Env` subclasses: the end of ``step``, ``render``,
    ``close``, ``state``, ``trajectory``, ``outcome`` and pickling (a pygame surface does
    not pickle; the copy makes a new one on demand)."""

    def _allocate_episode(self, model) -> None:
        """The buffers and counters of an episode on ``model`` (of ``self.scenario``): its
        workspace, state and observation, the states and clearances of every step, and an
        episode not yet reset."""
        # Room for the longest delay of any true plant the scenario may draw (random plants).
        self._ws = sized_workspace(model, max_delay_steps(self.scenario) + 1)
        self._state = np.zeros(2 * model.n)
        self._obs64 = np.zeros(observation_size(model.n))
        self._states = np.zeros((model.n_steps + 1, 2 * model.n))
        self._clearances = np.zeros(model.n_steps + 1)
        self._steps = 0
        self._energy = 0.0
        self._cost = 0.0
        self._min_clearance = math.inf
        self._outcome: Outcome | None = None
        self._needs_reset = True
        self._renderer = None

    def _start_costs(self, info: dict) -> dict:
        """A reset's ``info`` with the cost keys of a step (0: no step ran), and the
        episode's cost started at 0."""
        self._cost = 0.0
        info["cost"] = info["cost_continuous"] = 0.0
        return info

    def _end_step(self, outcome: int, score: float, reward: float, make_info: Callable[[], dict]):
        """``step``'s return once the rules played it: ``make_info`` is called after the
        outcome is set; ``info`` adds the step's safety costs from its ``min_clearance``
        (:mod:`ua_env.envs.safety`), and at an episode's end its score, final error,
        ``is_success`` (reached the goal with no failure) and ``episode_cost``."""
        terminated = outcome != RUNNING
        if terminated:
            self._outcome = Outcome(outcome)
        self._needs_reset = terminated
        info = make_info()
        d_r = self.model.danger_distance
        info["cost"] = step_cost(info["min_clearance"], d_r)
        info["cost_continuous"] = continuous_cost(info["min_clearance"], d_r)
        self._cost += info["cost"]
        if terminated:
            info["episode_cost"] = self._cost
            info["score"] = float(score)
            info["final_error"] = float(final_errors(self._state, self.model.goal, self.model.n))
            info["is_success"] = bool(
                reaches_goal(outcome, info["final_error"], self.model.goal_tolerance)
            )
        if self.render_mode == "human":
            self.render()
        return self._observation(), reward * self.reward_scale, terminated, False, info

    @property
    def state(self) -> np.ndarray:
        """A copy of the current state (q, qdot)."""
        return self._state.copy()

    @property
    def trajectory(self) -> np.ndarray:
        """States of the current episode so far, shape (steps + 1, 2n)."""
        return self._states[: self._steps + 1].copy()

    @property
    def outcome(self) -> Outcome | None:
        """How the episode ended, or None while it runs."""
        return self._outcome

    def render(self):
        if self.render_mode is None:
            gym.logger.warn(
                "render() called without a render_mode; pass render_mode='rgb_array' or 'human'"
            )
            return None
        if self._renderer is None:
            from ua_env.viz.render import ArmRenderer

            self._renderer = ArmRenderer(self.scenario, mode=self.render_mode)
        return self._renderer.render(
            self.trajectory, self._steps * self.model.time_step, fps=self.metadata["render_fps"]
        )

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state
