"""A Stable-Baselines3 ``VecEnv`` over the batch engine (SB3 does not take Gymnasium vector envs).

>>> from ua_env.envs.sb3_vec_env import UnderactuatedAvoidVecEnv
>>> venv = UnderactuatedAvoidVecEnv(num_envs=8)          # doctest: +SKIP
>>> model = MaskablePPO("MlpPolicy", venv)               # doctest: +SKIP

It follows SB3's conventions: an episode that ends is reset at once, the returned
observation is the new episode's first, and ``infos[i]["terminal_observation"]`` holds the
last one; ``infos[i]["TimeLimit.truncated"]`` is True when the episode was cut by
``max_episode_steps`` rather than ending. ``env_method("action_masks")`` answers for
sb3-contrib's MaskablePPO. Stepping is one compiled, parallel call for all envs.

With ``random_layouts=True`` every env draws a new obstacle layout at each of its resets,
from its own stream: ``venv.seed(s)`` seeds env i with s + i, the layouts and episodes of
``DummyVecEnv`` over scalar ``UnderactuatedAvoidRandom-v0`` envs seeded the same way.
With ``random_plants=True`` (``UnderactuatedAvoidRobust-v0``) each env draws a new true
plant at each of its resets the same way. Gymnasium's name for SB3's convention is
``AutoresetMode.SAME_STEP``, which ``metadata`` declares.

Every ``infos[i]`` holds the step's ``energy``, ``min_clearance``, ``outcome``,
``action_mask`` and safety costs ``cost`` and ``cost_continuous``
(:mod:`ua_env.envs.safety`); at an episode's end also ``score``,
``episode_min_clearance``, ``final_error``, ``is_success`` and ``episode_cost`` (SB3's
``VecMonitor(venv, info_keywords=("episode_cost",))`` puts it in its episode statistics).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from ua_env.envs.episodes import attach_episodes
from ua_env.envs.safety import continuous_cost, step_cost
from ua_env.envs.settings import EnvSettings
from ua_env.io.cost import MAX_SUB_ENVS, check_job_cost
from ua_env.scenarios.layouts import LayoutSettings
from ua_env.scenarios.scenario import Scenario

__all__ = ["UnderactuatedAvoidVecEnv"]


class UnderactuatedAvoidVecEnv(VecEnv):
    """``num_envs`` episodes of one scenario as an SB3 ``VecEnv``.

    Args:
        num_envs: number of envs.
        scenario, virtual_force, reward_scale, random_layouts, layout_settings: as for
            :class:`ua_env.envs.env.UnderactuatedAvoidEnv`.
        random_plants, plant, uncertainty: as there too.
        max_episode_steps: truncate after this many intervals (default None: no limit,
            every episode ends by itself after the scenario's K intervals).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 8,
        scenario: Scenario | str | Path = "paper",
        *,
        virtual_force: bool = True,
        reward_scale: float = 1.0,
        max_episode_steps: int | None = None,
        random_layouts: bool = False,
        layout_settings: LayoutSettings | None = None,
        random_plants: bool = False,
        plant: str | None = None,
        uncertainty=None,
    ):
        check_job_cost(  # before anything is built for them
            "make_vec", rows=num_envs, name="num_envs", unit="sub-envs", max_rows=MAX_SUB_ENVS
        )
        spaces = attach_episodes(
            self,
            num_envs,
            EnvSettings(
                scenario,
                virtual_force=virtual_force,
                reward_scale=reward_scale,
                random_layouts=random_layouts,
                layout_settings=layout_settings,
                random_plants=random_plants,
                plant=plant,
                uncertainty=uncertainty,
            ),
            max_episode_steps,
        )
        super().__init__(num_envs, *spaces)
        self.render_mode = None
        self._actions: np.ndarray | None = None
        self._all = np.ones(num_envs, dtype=bool)
        self._episode_cost = np.zeros(num_envs)

    # -- the VecEnv protocol ---------------------------------------------------------
    def reset(self) -> np.ndarray:
        if any(s is not None for s in self._seeds):
            self.episodes.seed(self._seeds)
        self.episodes.reset()
        self._episode_cost[:] = 0.0
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return self.episodes.observations()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = self.episodes.check_actions(np.asarray(actions).reshape(-1))

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        ep = self.episodes
        result = ep.step(self._actions, self._all)
        self._actions = None
        terminated, truncated = result["terminated"], result["truncated"]
        dones = terminated | truncated
        observations = ep.observations()
        masks = ep.action_masks()
        labels = ep.outcome_labels()
        errors, reached = ep.final_errors(), ep.reached_goal()
        cost = step_cost(result["min_clearance"], ep.models.danger_distance)
        cost_continuous = continuous_cost(result["min_clearance"], ep.models.danger_distance)
        self._episode_cost += cost
        infos: list[dict[str, Any]] = []
        for e in range(self.num_envs):
            info: dict[str, Any] = {
                "energy": float(result["energy"][e]),
                "min_clearance": float(result["min_clearance"][e]),
                "outcome": labels[e],
                "action_mask": masks[e],
                "cost": float(cost[e]),
                "cost_continuous": float(cost_continuous[e]),
            }
            if dones[e]:
                info["terminal_observation"] = observations[e]
                info["TimeLimit.truncated"] = bool(truncated[e] and not terminated[e])
                info["score"] = ep.score(e)
                info["episode_min_clearance"] = float(ep.min_clearance[e])
                info["final_error"] = float(errors[e])
                info["is_success"] = bool(reached[e])
                info["episode_cost"] = float(self._episode_cost[e])
            infos.append(info)
        if dones.any():
            ep.reset(dones)
            self._episode_cost[dones] = 0.0
            observations = ep.observations()
        return observations, (result["reward"] * self.reward_scale).astype(np.float32), dones, infos

    def close(self) -> None:
        pass

    def action_masks(self) -> np.ndarray:
        """(E, P) bool, the admissible PSCs of every env."""
        return self.episodes.action_masks()

    def _action_mask_of(self, e: int) -> np.ndarray:
        return self.episodes.action_masks()[e]

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        rows = self._get_indices(indices)
        if method_name == "action_masks":
            masks = self.episodes.action_masks()
            return [masks[i] for i in rows]
        raise AttributeError(
            f"UnderactuatedAvoidVecEnv has no per-env method {method_name!r}; "
            "only 'action_masks' is supported"
        )

    def get_attr(self, attr_name: str, indices=None) -> list:
        rows = self._get_indices(indices)
        if attr_name == "action_masks":  # what sb3-contrib's is_masking_supported looks for
            return [functools.partial(self._action_mask_of, i) for i in rows]
        if attr_name in ("render_mode",):
            return [None for _ in rows]
        if attr_name == "scenario":
            return [self.episodes.scenarios[i] for i in rows]
        if attr_name in ("reward_scale", "observation_space", "action_space"):
            return [getattr(self, attr_name) for _ in rows]
        if attr_name == "virtual_force":
            return [self.episodes.virtual_force for _ in rows]
        raise AttributeError(f"UnderactuatedAvoidVecEnv envs have no attribute {attr_name!r}")

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(
            f"cannot set {attr_name!r}: the envs of UnderactuatedAvoidVecEnv share one engine"
        )

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]
