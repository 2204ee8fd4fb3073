"""The torque env on the random layouts of ``UnderactuatedAvoidRandom-v0``: the env whose
episodes the torque expert datasets hold (:mod:`optimizers.datasets.expert`), and the one SAC
trains on for random layouts (:mod:`optimizers.solvers.sac`).

:class:`~ua_env.envs.torque_env.UnderactuatedAvoidTorqueEnv` plays one scenario;
:class:`TorqueLayoutEnv` plays a layout of the PSC random-layout env's base at every reset,
``reset(options={"layout_seed": s})`` layout ``s`` of
:func:`ua_env.scenarios.layouts.seeded_layout` (the same for good), a plain ``reset()`` a
fresh draw from ``np_random`` (a stream no layout seed reaches, so training on plain resets
never sees a held-out or validation layout). Each layout runs on the physical plant with the
same motor limits, so that every episode shares one action space. Importing this module registers it
as :data:`TORQUE_LAYOUTS_ENV_ID`, so that a dataset's recorded env spec can make it again
(datasets written before the module moved here name ``optimizers.datasets.torque_layouts``,
which re-exports it). :func:`play_torque_layouts` plays a torque policy on named layouts.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import gymnasium as gym
import numpy as np

from ua_env.envs.torque_env import UnderactuatedAvoidTorqueEnv
from ua_env.scenarios.layouts import random_layout, seeded_layout
from ua_env.scenarios.scenario import Scenario, load_scenario
from ua_env.scenarios.torque_task import TORQUE_LIMITS

__all__ = ["TORQUE_LAYOUTS_ENV_ID", "TorqueLayoutEnv", "layout_torque_scenario",
           "play_torque_layouts"]

#: The id under which this module registers :class:`TorqueLayoutEnv`.
TORQUE_LAYOUTS_ENV_ID = "UnderactuatedAvoidTorqueLayouts-v0"


def layout_torque_scenario(layout: Scenario, limits) -> Scenario:
    """``layout`` on the physical plant with the motor ``limits`` [N m] (one per motor)."""
    layout = layout.with_plant("physical")
    torque = tuple(float(x) for x in limits)
    return dataclasses.replace(layout, limits=dataclasses.replace(layout.limits, torque=torque))


class TorqueLayoutEnv(gym.Env):
    """The torque env (see :class:`~ua_env.envs.torque_env.UnderactuatedAvoidTorqueEnv`
    for spaces, rewards, episode end and info) on a new obstacle layout at every reset.

    Args:
        base: the scenario whose obstacles are redrawn (a name or a Scenario; default
            ``"paper"``, the base of ``UnderactuatedAvoidRandom-v0``).
        torque_limits: the motors' limits [N m], the action box; default the torque
            task's (:data:`ua_env.scenarios.torque_task.TORQUE_LIMITS`).
        control_steps, reward_scale: as for the torque env.

    ``info`` adds ``layout_seed`` after a reset that named one.
    """

    metadata = {"render_modes": []}

    def __init__(self, base: Scenario | str = "paper", *, torque_limits=TORQUE_LIMITS,
                 control_steps: int = 5, reward_scale: float = 1.0):  # fmt: skip
        self.base = load_scenario(base)
        self.torque_limits = tuple(float(x) for x in torque_limits)
        self.control_steps = control_steps
        self.reward_scale = reward_scale
        # The base itself fixes the spaces (every layout of it shares them) and checks the
        # arguments with the torque env's own messages.
        self._env = self._torque_env(self.base)
        self.observation_space = self._env.observation_space
        self.action_space = self._env.action_space

    def _torque_env(self, layout: Scenario) -> UnderactuatedAvoidTorqueEnv:
        return UnderactuatedAvoidTorqueEnv(
            layout_torque_scenario(layout, self.torque_limits),
            control_steps=self.control_steps,
            reward_scale=self.reward_scale,
        )

    @property
    def scenario(self) -> Scenario:
        """The scenario of the current episode (the base before the first reset)."""
        return self._env.scenario

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """A new layout: ``options={"layout_seed": s}`` layout ``s``, else a fresh draw."""
        super().reset(seed=seed)
        options = dict(options or {})
        layout_seed = options.pop("layout_seed", None)
        if options:
            raise ValueError(f"the only reset option is layout_seed, got {sorted(options)}")
        if layout_seed is None:
            layout = random_layout(self.base, self.np_random)
        else:
            layout = seeded_layout(self.base, int(layout_seed))
        self._env = self._torque_env(layout)
        obs, info = self._env.reset()
        if layout_seed is not None:
            info["layout_seed"] = int(layout_seed)
        return obs, info

    def step(self, action):
        return self._env.step(np.asarray(action))


def play_torque_layouts(act: Callable[[np.ndarray], np.ndarray], env: gym.Env,
                        seeds: Sequence[int]) -> list[dict]:  # fmt: skip
    """The policy ``act`` (an observation to the motor torques) played once on each layout
    of ``seeds`` in ``env`` (a :class:`TorqueLayoutEnv`, or a dataset's recovered one): a
    row per layout with ``layout_seed``, ``outcome``, ``energy`` (the episode's E),
    ``score``, ``final_error`` (rad; NaN after a failure) and ``reached_goal``, the keys of
    :func:`optimizers.solvers.ppo.policy.evaluate_layouts`' rows."""
    rows = []
    for seed in seeds:
        obs, _ = env.reset(options={"layout_seed": int(seed)})
        while True:
            obs, _, terminated, truncated, info = env.step(act(obs))
            if terminated or truncated:
                break
        rows.append({
            "layout_seed": int(seed),
            "outcome": info["outcome"],
            "energy": float(info["total_energy"]),
            "score": float(info.get("score", np.nan)),
            "final_error": float(info.get("final_error", np.nan)),
            "reached_goal": bool(info.get("is_success", False)),
        })  # fmt: skip
    return rows


if TORQUE_LAYOUTS_ENV_ID not in gym.registry:
    gym.register(
        id=TORQUE_LAYOUTS_ENV_ID,
        entry_point="optimizers.common.torque_layouts:TorqueLayoutEnv",
    )
