"""Deprecated: where the Stable-Baselines3 VecEnv used to live; it is now
:mod:`ua_env.envs.sb3_vec_env`. Kept so that ``from ua_env.sb3_vec_env import
UnderactuatedAvoidVecEnv``, the import the docs gave before the subpackages, still works."""

from ua_env.envs.sb3_vec_env import UnderactuatedAvoidVecEnv

__all__ = ["UnderactuatedAvoidVecEnv"]
