"""ua-env: obstacle avoidance of underactuated planar manipulators by switching PSCs.

Importing the package registers the Gymnasium ids (see :mod:`ua_env.registration`):

>>> import gymnasium as gym
>>> import ua_env
>>> env = gym.make("UnderactuatedAvoid-v0")

Public API:

* :func:`load_scenario`, :func:`save_scenario`, :class:`Scenario` and its parts;
* :func:`simulate` (one PSC sequence) and :class:`SimulationResult`;
* :class:`UnderactuatedAvoidEnv`, :class:`Outcome`.
"""

from ua_env.env import UnderactuatedAvoidEnv
from ua_env.outcome import Outcome
from ua_env.registration import register_envs
from ua_env.scenario import (
    Arm,
    Circle,
    Controller,
    Limits,
    Motion,
    Polygon,
    Scenario,
    ScenarioError,
    Segment,
    VirtualSpringDamper,
    builtin_scenarios,
    load_scenario,
    save_scenario,
)
from ua_env.simulate import SimulationResult, simulate

__version__ = "0.1.0"

__all__ = [
    "Arm",
    "Circle",
    "Controller",
    "Limits",
    "Motion",
    "Outcome",
    "Polygon",
    "Scenario",
    "ScenarioError",
    "Segment",
    "SimulationResult",
    "UnderactuatedAvoidEnv",
    "VirtualSpringDamper",
    "builtin_scenarios",
    "load_scenario",
    "register_envs",
    "save_scenario",
    "simulate",
]

register_envs()
