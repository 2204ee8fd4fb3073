"""Wrappers: Safety-Gymnasium's step for the ua-env envs.

Safety-Gymnasium and OmniSafe step a constrained env as ``obs, reward, cost, terminated,
truncated, info = env.step(action)``; Gymnasium's API has no place for the cost, so every
ua-env env reports it in ``info["cost"]`` (:mod:`ua_env.envs.safety`: 1.0 for a step
inside an obstacle's dangerous zone d_r, else 0.0). :class:`SafetyStep` moves it into the
tuple, as Safety-Gymnasium's own ``Gymnasium2SafetyGymnasium`` wrapper does, and
:class:`SafetyVectorStep` does the same for the native vector envs. Neither depends on
safety-gymnasium or omnisafe.

>>> import gymnasium as gym
>>> import ua_env
>>> from ua_env.wrappers import SafetyStep
>>> env = SafetyStep(gym.make("UnderactuatedAvoid-v0"))
>>> obs, info = env.reset()
>>> obs, reward, cost, terminated, truncated, info = env.step(2)
>>> cost
0.0
"""

from __future__ import annotations

import gymnasium as gym
from gymnasium.vector import VectorEnv, VectorWrapper

__all__ = ["SafetyStep", "SafetyVectorStep"]


def _cost_key(continuous: bool) -> str:
    return "cost_continuous" if continuous else "cost"


def _cost_of(info, key: str):
    try:
        return info[key]
    except KeyError:
        raise ValueError(
            f"the wrapped env's step info has no {key!r}: SafetyStep needs an env that "
            "reports its safety cost there (every ua-env env does)"
        ) from None


class SafetyStep(gym.Wrapper):
    """``step`` returns ``(obs, reward, cost, terminated, truncated, info)``.

    ``cost`` is the step's ``info["cost"]`` (a float; ``info`` keeps it, and at an
    episode's end ``info["episode_cost"]``), or ``info["cost_continuous"]`` with
    ``continuous=True``. ``reset`` is unchanged: ``(obs, info)``. An env whose info has no
    such key is a ``ValueError`` at its first step.

    Args:
        env: a Gymnasium env that reports ``info["cost"]``.
        continuous: return the continuous cost (the step's depth into the zone) instead.
    """

    def __init__(self, env: gym.Env, *, continuous: bool = False):
        super().__init__(env)
        self.cost_key = _cost_key(bool(continuous))

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, _cost_of(info, self.cost_key), terminated, truncated, info


class SafetyVectorStep(VectorWrapper):
    """:class:`SafetyStep` for a vector env: ``step`` returns ``(obs, rewards, costs,
    terminated, truncated, infos)``, ``costs`` the (E,) array ``infos["cost"]`` (or
    ``infos["cost_continuous"]`` with ``continuous=True``)."""

    def __init__(self, env: VectorEnv, *, continuous: bool = False):
        super().__init__(env)
        self.cost_key = _cost_key(bool(continuous))

    def step(self, actions):
        obs, rewards, terminated, truncated, infos = self.env.step(actions)
        return obs, rewards, _cost_of(infos, self.cost_key), terminated, truncated, infos
