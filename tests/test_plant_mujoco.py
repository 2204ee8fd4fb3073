"""The physical plant's dynamics against MuJoCo, the field's reference simulator.

The arm becomes an MJCF model: a chain of bodies with hinge joints about z, each link's
mass, centre of mass and moment of inertia from the scenario, no gravity, no contacts, no
damping, no armature, a motor on every actuated joint and none on the passive ones. Both
simulators integrate the same random piecewise-constant torques with classic RK4 at the
scenario's step h (MuJoCo's ``integrator="RK4"``, which holds the controls over a step as
:func:`ua_env.physics.plant.integrate_plant` does). The joint trajectories must agree to
1e-8 over 2 s: any difference in the mass matrix, the Coriolis terms or the integrator
would show at once.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import ua_env
from ua_env.physics.model import compile_model
from ua_env.physics.plant import integrate_plant

mujoco = pytest.importorskip("mujoco")


def arm_mjcf(scenario) -> str:
    """The scenario's arm as MJCF. Link i's frame sits at joint i with x along the link."""
    arm = scenario.arm
    bodies = ""
    for i in range(arm.n_joints):
        offset = 0.0 if i == 0 else arm.lengths[i - 1]
        inertia = arm.inertias[i]
        # Only I_zz enters a planar motion about z; the other two only need to be a valid
        # (triangle-inequality) inertia.
        bodies += (
            f'<body name="link{i}" pos="{offset!r} 0 0">'
            f'<joint name="joint{i}" type="hinge" axis="0 0 1" damping="0" armature="0"/>'
            f'<inertial pos="{arm.com[i]!r} 0 0" mass="{arm.masses[i]!r}" '
            f'diaginertia="{inertia * 1e-3!r} {inertia!r} {inertia!r}"/>'
        )
    bodies += "</body>" * arm.n_joints
    motors = "".join(f'<motor joint="joint{a}" gear="1"/>' for a in arm.active)
    return (
        '<mujoco model="arm"><option timestep="'
        f'{scenario.time_step!r}" integrator="RK4" gravity="0 0 0">'
        '<flag contact="disable"/></option>'
        f"<worldbody>{bodies}</worldbody><actuator>{motors}</actuator></mujoco>"
    )


def run_mujoco(scenario, x0, torques):
    model = mujoco.MjModel.from_xml_string(arm_mjcf(scenario))
    data = mujoco.MjData(model)
    n = scenario.n_joints
    data.qpos[:] = x0[:n]
    data.qvel[:] = x0[n:]
    states = [np.concatenate([data.qpos, data.qvel])]
    for tau in torques:
        data.ctrl[:] = tau
        mujoco.mj_step(model, data)
        states.append(np.concatenate([data.qpos, data.qvel]))
    return np.array(states)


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
