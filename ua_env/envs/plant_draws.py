"""Domain randomisation: a true plant per episode, for the scalar and the vector envs.

With ``random_plants=True`` (``UnderactuatedAvoidRobust-v0``) every reset draws the *true
plant* of the episode from the scenario's ``[uncertainty]`` table, while the controller
keeps the nominal model, exactly as :func:`ua_env.evaluate_robustness` plays a policy
(docs/robustness.md, "Domain-randomised PPO"):

* the draw is draw 0 of a *plant seed* in the training namespace of
  :func:`ua_env.sample_models` (``sample_models(scenario, 1, seed=plant_seed)``): the
  scenario's held-out draws come from a namespace no seed reaches, so no reset ever plays
  one of them;
* the plant seed comes from the env's ``np_random`` (so ``reset(seed=s)`` repeats the same
  plants), always in ``[TRAINING_PLANT_SEED_MIN, 2**63)``; the seeds below it are never
  drawn by a reset and serve as validation plants (``reset(options={"plant_seed": s})``);
* the policy observes the *measured* state, the true one plus the step's measurement noise
  (the draw the controller sees, :func:`~ua_env.physics.plant.measured_state`), through the
  nominal model; the action mask is the controller's admissibility test at that state.
"""

from __future__ import annotations

import numpy as np

from ua_env.io.checks import check_int
from ua_env.physics.model import Model, compile_model
from ua_env.physics.plant import measured_state
from ua_env.rollouts.sampling import PlantDraw, draw_plants
from ua_env.scenarios.scenario import Scenario

__all__ = [
    "TRAINING_PLANT_SEED_MIN",
    "check_plant_arguments",
    "check_plant_seed",
    "draw_plant_seed",
    "measured",
    "plant_model",
]

#: Resets draw plant seeds in [TRAINING_PLANT_SEED_MIN, 2**63); the ones below are for
#: validation (``reset(options={"plant_seed": s})``) and are never drawn by a reset.
TRAINING_PLANT_SEED_MIN = 2**32
_SEED_END = 2**63


def check_plant_arguments(scenario: Scenario, random_plants, random_layouts: bool) -> bool:
    """Check ``random_plants`` for ``scenario`` (one-line errors naming the problem);
    returns it as a bool."""
    if not isinstance(random_plants, bool | np.bool_):
        raise TypeError(f"random_plants must be True or False, got {random_plants!r}")
    if not random_plants:
        return False
    if random_layouts:
        raise ValueError("random_plants and random_layouts cannot be combined (yet)")
    if not scenario.plant_spec.is_physical:
        raise ValueError(
            f"random_plants needs the physical plant, but scenario {scenario.name!r} runs "
            "plant = 'paper' (pass plant='physical', or use UnderactuatedAvoidRobust-v0)"
        )
    if scenario.uncertainty.is_zero:
        raise ValueError(
            f"random_plants needs model error or noise, but scenario {scenario.name!r} has an "
            "empty [uncertainty] table (pass uncertainty=..., docs/robustness.md)"
        )
    return True


def check_plant_seed(seed) -> int:
    """A plant seed given by a user: an integer in [0, 2**63)."""
    return check_int("plant_seed", seed, minimum=0, maximum=_SEED_END - 1)


def draw_plant_seed(rng: np.random.Generator) -> int:
    """The next training plant seed of ``rng``, in [TRAINING_PLANT_SEED_MIN, 2**63)."""
    return int(rng.integers(TRAINING_PLANT_SEED_MIN, _SEED_END))


def plant_model(scenario: Scenario, plant_seed: int) -> tuple[PlantDraw, Model]:
    """The true plant of ``plant_seed`` (row 0 of ``sample_models(scenario, 1, plant_seed)``)
    and its compiled model: the nominal controller driving that plant."""
    draw = draw_plants(scenario, 1, plant_seed)[0]
    return draw, compile_model(scenario, plant=draw.plant, disturbances=draw.disturbances)


def measured(model: Model, state: np.ndarray, step: int) -> np.ndarray:
    """What the controller of ``model`` measures of ``state`` at global step ``step``."""
    return measured_state(state, step, model.q_noise, model.qd_noise, model.noise_seed)
