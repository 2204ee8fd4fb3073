"""What the two single-arm envs share beyond their rules: drawing the episode, closing the
window, pickling without it, and saying how the episode ended.

:class:`~ua_env.envs.env.UnderactuatedAvoidEnv` (a PSC per interval) and
:class:`~ua_env.envs.torque_env.UnderactuatedAvoidTorqueEnv` (motor torques) both keep
``scenario``, ``model``, ``render_mode``, ``metadata["render_fps"]``, the states so far
(``trajectory``), the steps run (``_steps``), the outcome (``_outcome``, None while the
episode runs) and a renderer made on the first :meth:`render` (``_renderer``).
"""

from __future__ import annotations

import gymnasium as gym

from ua_env.physics.outcome import Outcome

__all__ = ["ArmEnvDisplay"]


class ArmEnvDisplay:
    """Mixin of :class:`gymnasium.Env` subclasses: ``render``, ``close``, ``outcome`` and
    pickling (a pygame surface does not pickle; the copy makes a new one on demand)."""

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
