"""The physical plant's dynamics against MuJoCo, the field's reference simulator.

The arm becomes an MJCF model (``tests/helpers_mujoco.py``): a chain of bodies with hinge
joints about z, the scenario's masses, centres of mass and inertias, motors on the actuated
joints only. Both simulators integrate the same random piecewise-constant torques with
classic RK4 at the scenario's step h (MuJoCo's ``integrator="RK4"``, which holds the
controls over a step as :func:`ua_env.physics.plant.integrate_plant` does). The joint
trajectories must agree to 1e-8 over 2 s: any difference in the mass matrix, the Coriolis
terms or the integrator would show at once.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers_mujoco import run_mujoco

import ua_env
from ua_env.physics.model import compile_model
from ua_env.physics.plant import integrate_plant

pytest.importorskip("mujoco")


@pytest.mark.parametrize("name", ["paper", "four-link"])
def test_plant_matches_mujoco(name):
    scenario = dataclasses.replace(ua_env.load_scenario(name), plant="physical")
    model = compile_model(scenario)
    rng = np.random.default_rng(2026)
    steps = round(2.0 / scenario.time_step)
    hold = 10  # a new torque every 0.1 s
    levels = rng.normal(0.0, 0.05, (steps // hold, model.m))
    torques = np.repeat(levels, hold, axis=0)
    x0 = np.concatenate([rng.uniform(-1.0, 1.0, model.n), rng.normal(0.0, 0.5, model.n)])
    ours = integrate_plant(model, x0, torques)
    reference = run_mujoco(scenario, x0, torques)
    assert np.max(np.abs(ours[-1] - x0)) > 0.5  # the arm moved well away from its start
    np.testing.assert_allclose(ours, reference, rtol=0, atol=1e-8)
