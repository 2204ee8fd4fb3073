"""A Stable-Baselines3 ``VecEnv`` over the torque env's native vector env (SB3 does not take
Gymnasium vector envs).

>>> from ua_env.envs.torque_sb3_vec_env import UnderactuatedAvoidTorqueVecEnv
>>> venv = UnderactuatedAvoidTorqueVecEnv(num_envs=8)        # doctest: +SKIP
>>> model = SAC("MlpPolicy", venv)                            # doctest: +SKIP

Each env is an :class:`~ua_env.envs.torque_env.UnderactuatedAvoidTorqueEnv` with the same
arguments, and all of them step in the one compiled, parallel call of
:class:`~ua_env.envs.torque_vector_env.UnderactuatedAvoidTorqueVectorEnv`. It follows SB3's
conventions, as :class:`~ua_env.envs.sb3_vec_env.UnderactuatedAvoidVecEnv` does for the PSC
env: an episode that ends is reset at once, the returned observation is the new episode's
first, ``infos[i]["terminal_observation"]`` holds the last one and
``infos[i]["TimeLimit.truncated"]`` is True when ``max_episode_steps`` cut the episode
rather than its horizon or a failure ending it (Gymnasium's name for this is
``AutoresetMode.SAME_STEP``, which ``metadata`` declares).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from ua_env.envs.torque_vector_env import UnderactuatedAvoidTorqueVectorEnv
from ua_env.scenarios.scenario import Scenario

__all__ = ["UnderactuatedAvoidTorqueVecEnv"]



class UnderactuatedAvoidTorqueVecEnv(VecEnv):
    """``num_envs`` episodes of the torque env as an SB3 ``VecEnv``.

    Args:
        num_envs: number of envs.
        scenario, control_steps, reward_scale: as for
            :class:`~ua_env.envs.torque_env.UnderactuatedAvoidTorqueEnv`.
        max_episode_steps: truncate after this many actions (default None: every episode
            ends by itself at the horizon).

    ``infos[i]`` holds the scalar env's info (``energy``, ``total_energy``,
    ``min_clearance``, ``episode_min_clearance``, ``torque``, ``outcome``, ``time``,
    ``steps`` and, at the end of an episode, ``score``, ``final_error`` and
    ``is_success``), with the same values and Python types.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 8,
        scenario: Scenario | str | Path | None = None,
        *,
        control_steps: int = 5,
        reward_scale: float = 1.0,
        max_episode_steps: int | None = None,
    ):
        self.vector = UnderactuatedAvoidTorqueVectorEnv(
            num_envs,
            scenario,
            control_steps=control_steps,
            reward_scale=reward_scale,
            max_episode_steps=max_episode_steps,
        )
        self.render_mode = None  # before VecEnv's constructor, which warns if it is unset
        super().__init__(
            num_envs, self.vector.single_observation_space, self.vector.single_action_space
        )
        self.scenario = self.vector.scenario
        self.control_steps = self.vector.control_steps
        self.reward_scale = self.vector.reward_scale
        self._actions: np.ndarray | None = None

    # -- the VecEnv protocol ---------------------------------------------------------
    def reset(self) -> np.ndarray:
        # The episodes are deterministic: a seed only seeds the vector env's np_random.
        seeds = [s for s in self._seeds if s is not None]
        observations, _ = self.vector.reset(seed=seeds[0] if seeds else None)
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return observations

    def step_async(self, actions: np.ndarray) -> None:
        # SB3 hands (N, m) actions; a (N * m,) vector of one env row per m is refused by
        # the vector env's shape check, which names the shape it expected.
        self._actions = np.asarray(actions)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        vector = self.vector
        observations, rewards, terminated, truncated, step_infos = vector.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        infos: list[dict[str, Any]] = []
        keys = [key for key in step_infos if not key.startswith("_")]
        for e in range(self.num_envs):
            # the vector env's "_key" masks say which envs a key holds a value for
            info: dict[str, Any] = {
                key: _item(step_infos[key][e]) for key in keys if step_infos[f"_{key}"][e]
            }
            if dones[e]:
                info["terminal_observation"] = observations[e]
                info["TimeLimit.truncated"] = bool(truncated[e] and not terminated[e])
            infos.append(info)
        if dones.any():
            # SB3 resets in the same step; the vector env would on the next one (NEXT_STEP),
            # so its rows are reset here and its pending autoreset cleared.
            vector._reset_rows(dones)
            vector._autoreset[dones] = False
            observations = vector._observations()
        return observations, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.vector.close()

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        raise AttributeError(
            f"UnderactuatedAvoidTorqueVecEnv has no per-env method {method_name!r}: its envs "
            "share one engine"
        )

    def get_attr(self, attr_name: str, indices=None) -> list:
        rows = self._get_indices(indices)
        if attr_name in ("render_mode", "scenario", "control_steps", "reward_scale",
                         "observation_space", "action_space"):  # fmt: skip
            return [getattr(self, attr_name) for _ in rows]
        raise AttributeError(f"UnderactuatedAvoidTorqueVecEnv envs have no attribute {attr_name!r}")

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(
            f"cannot set {attr_name!r}: the envs of UnderactuatedAvoidTorqueVecEnv share one "
            "engine"
        )

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]


def _item(value):
    """A NumPy scalar as the Python value the scalar env's info holds; arrays copied."""
    if isinstance(value, np.ndarray):
        return value.copy()
    return value.item() if isinstance(value, np.generic) else value
