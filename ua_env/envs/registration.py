"""The Gymnasium ids that ``import ua_env`` registers.

Each id is a scenario plus settings (docs/architecture.md, "Scenarios are data"), not a
subclass. Registration is idempotent: importing twice, or calling :func:`register_envs`
again, changes nothing.

* ``UnderactuatedAvoid-v0``: the paper scenario (any other through ``scenario=``).
* ``UnderactuatedAvoidRandom-v0``: the paper's arm and task with a new random obstacle
  layout at every reset (``random_layouts=True``, see
  :class:`~ua_env.envs.env.UnderactuatedAvoidEnv`).
* ``UnderactuatedAvoidRobust-v0``: domain randomisation, a new true plant at every reset
  (``random_plants=True``) in the robustness benchmark's setting
  (:mod:`ua_env.scenarios.robust_benchmark`: the paper scenario on the physical plant,
  +-5 % model error, measurement noise).

All have the native vector env as their ``vector_entry_point``: ``gym.make_vec`` returns
an :class:`~ua_env.envs.vector_env.UnderactuatedAvoidVectorEnv`, whose sub-envs each run on
their own model row (random layouts and random plants included).

* ``UnderactuatedAvoidTorque-v0`` (:data:`TORQUE_ENV_ID`): the motors commanded directly,
  :class:`~ua_env.envs.torque_env.UnderactuatedAvoidTorqueEnv` (the paper scenario on the
  physical plant with the motor limits of :mod:`ua_env.scenarios.torque_task`). It ends
  its own episodes at the horizon (no ``TimeLimit``); its native vector env is
  :class:`~ua_env.envs.torque_vector_env.UnderactuatedAvoidTorqueVectorEnv`.

No id has a time limit (``max_episode_steps=None``): every episode ends by itself after the
K intervals of whatever scenario it plays (terminated, outcome "completed"; the observation
holds the time left, so that end is part of the task, not a cut), and a fixed limit would be
wrong for every ``scenario=`` with another K. So ``env.spec.max_episode_steps`` is None
unless the caller passes ``max_episode_steps=`` to ``gym.make`` or ``gym.make_vec``: that
limit then cuts episodes (truncated) after that many intervals, and the spec reports it.
"""

from __future__ import annotations

import gymnasium as gym

from ua_env.envs.settings import EnvSettings
from ua_env.scenarios.robust_benchmark import (
    BENCHMARK_PLANT,
    BENCHMARK_SCENARIO,
    BENCHMARK_UNCERTAINTY,
)

__all__ = ["ENV_IDS", "TORQUE_ENV_ID", "register_envs"]

#: The settings of each id (:class:`~ua_env.envs.settings.EnvSettings`).
_SETTINGS = {
    "UnderactuatedAvoid-v0": EnvSettings("paper"),
    "UnderactuatedAvoidRandom-v0": EnvSettings("paper", random_layouts=True),
    "UnderactuatedAvoidRobust-v0": EnvSettings(
        BENCHMARK_SCENARIO,
        random_plants=True,
        plant=BENCHMARK_PLANT,
        uncertainty=BENCHMARK_UNCERTAINTY.to_dict(),
    ),
}
#: id -> the keyword arguments of UnderactuatedAvoidEnv it stands for
ENV_IDS: dict[str, dict] = {env_id: settings.keywords() for env_id, settings in _SETTINGS.items()}

_VECTOR_ENTRY_POINT = "ua_env.envs.vector_env:UnderactuatedAvoidVectorEnv"

#: The torque env's id (not in :data:`ENV_IDS`, whose ids all choose PSCs).
TORQUE_ENV_ID = "UnderactuatedAvoidTorque-v0"


def register_envs() -> None:
    """Register every id in :data:`ENV_IDS`, and :data:`TORQUE_ENV_ID`, that is not
    registered yet."""
    for env_id, kwargs in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="ua_env.envs.env:UnderactuatedAvoidEnv",
            vector_entry_point=_VECTOR_ENTRY_POINT,
            kwargs=dict(kwargs),
            max_episode_steps=None,  # the scenario's K ends every episode (module docstring)
        )
    if TORQUE_ENV_ID not in gym.registry:
        gym.register(
            id=TORQUE_ENV_ID,
            entry_point="ua_env.envs.torque_env:UnderactuatedAvoidTorqueEnv",
            vector_entry_point="ua_env.envs.torque_vector_env:UnderactuatedAvoidTorqueVectorEnv",
        )
