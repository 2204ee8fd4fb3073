"""The Gymnasium ids that ``import ua_env`` registers.

Each id is a scenario plus settings (DESIGN.md section 6), not a subclass. Registration is
idempotent: importing twice, or calling :func:`register_envs` again, changes nothing.
"""

from __future__ import annotations

import gymnasium as gym

__all__ = ["ENV_IDS", "register_envs"]

#: id -> (keyword arguments of UnderactuatedAvoidEnv, max_episode_steps = K of the scenario)
ENV_IDS: dict[str, tuple[dict, int]] = {
    "UnderactuatedAvoid-v0": ({"scenario": "paper"}, 20),
}


def register_envs() -> None:
    """Register every id in :data:`ENV_IDS` that is not registered yet."""
    for env_id, (kwargs, max_steps) in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="ua_env.env:UnderactuatedAvoidEnv",
            vector_entry_point="ua_env.vector_env:UnderactuatedAvoidVectorEnv",
            kwargs=dict(kwargs),
            max_episode_steps=max_steps,
        )
