"""ua-env: obstacle avoidance of underactuated planar manipulators by switching PSCs.

Importing the package registers the Gymnasium ids (see :mod:`ua_env.envs.registration`):

>>> import gymnasium as gym
>>> import ua_env
>>> env = gym.make("UnderactuatedAvoid-v0")

Public API:

* :func:`load_scenario`, :func:`save_scenario`, :class:`Scenario` and its parts;
* :func:`simulate` (one PSC sequence) and :class:`SimulationResult`;
  :func:`simulate_torques` (a motor-torque sequence on the physical plant);
* :func:`simulate_batch` (many sequences, compiled, all cores) and :class:`BatchResult`;
* :func:`advance_states` (many states one interval on, for tree searches) and
  :class:`IntervalResult`;
* :func:`sample_models` (sampled true plants, docs/robustness.md), :func:`evaluate_robustness`
  (a plan or a policy on many of them) and :class:`RobustnessReport`, :class:`Uncertainty`;
  :func:`robustness_sweep` (RealAIGym's six robustness criteria) and :class:`SweepResult`;
* :class:`UnderactuatedAvoidEnv`, :class:`UnderactuatedAvoidVectorEnv`, :class:`Outcome`;
* :class:`SafetyStep`, :class:`SafetyVectorStep` (:mod:`ua_env.wrappers`): Safety-Gymnasium's
  step ``(obs, reward, cost, terminated, truncated, info)``;
* ``ua_env.envs.sb3_vec_env.UnderactuatedAvoidVecEnv``, the Stable-Baselines3 VecEnv (needs the
  ``rl`` extra, so it is not imported here).
"""

from ua_env.envs.env import UnderactuatedAvoidEnv
from ua_env.envs.registration import register_envs
from ua_env.envs.vector_env import UnderactuatedAvoidVectorEnv
from ua_env.physics import compile_notice
from ua_env.physics.outcome import Outcome
from ua_env.rollouts.batch import BatchResult, IntervalResult, advance_states, simulate_batch
from ua_env.rollouts.controller_memory import ControllerMemory
from ua_env.rollouts.robustness import RobustnessReport, evaluate_robustness
from ua_env.rollouts.robustness_sweep import SweepResult, robustness_sweep
from ua_env.rollouts.sampling import sample_models
from ua_env.rollouts.simulate import SimulationResult, simulate
from ua_env.rollouts.torques import simulate_torques
from ua_env.scenarios.scenario import (
    Arm,
    Circle,
    Controller,
    Limits,
    Motion,
    Polygon,
    Scenario,
    ScenarioError,
    Segment,
    Uncertainty,
    VirtualSpringDamper,
    builtin_scenarios,
    load_scenario,
    save_scenario,
)
from ua_env.wrappers import SafetyStep, SafetyVectorStep

__version__ = "0.1.0"

__all__ = [
    "Arm",
    "BatchResult",
    "Circle",
    "Controller",
    "ControllerMemory",
    "IntervalResult",
    "Limits",
    "Motion",
    "Outcome",
    "Polygon",
    "RobustnessReport",
    "SafetyStep",
    "SafetyVectorStep",
    "Scenario",
    "ScenarioError",
    "Segment",
    "SimulationResult",
    "SweepResult",
    "UnderactuatedAvoidEnv",
    "Uncertainty",
    "UnderactuatedAvoidVectorEnv",
    "VirtualSpringDamper",
    "advance_states",
    "builtin_scenarios",
    "evaluate_robustness",
    "load_scenario",
    "register_envs",
    "robustness_sweep",
    "sample_models",
    "save_scenario",
    "simulate",
    "simulate_batch",
    "simulate_torques",
]

register_envs()
# A line on stderr if this process has to compile the kernels (a cold cache: minutes).
compile_notice.install()
