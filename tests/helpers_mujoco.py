"""An independent model of the arm for the tests: the scenario's arm as a MuJoCo model.

The arm becomes an MJCF model: a chain of bodies with hinge joints about z, each link's
mass, centre of mass and moment of inertia from the scenario, no gravity, no contacts, no
damping, no armature, a motor on every actuated joint and none on the passive ones, MuJoCo's
classic RK4 (``integrator="RK4"``) at the scenario's step h, which holds the controls over a
step. ``tests/test_plant_mujoco.py`` checks the physical plant against it,
``tests/test_simulate_torques.py`` the torque replay.
"""

from __future__ import annotations

import numpy as np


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
    """The states (N + 1, 2n) of the arm from ``x0`` under ``torques`` (N, m), one row per
    step."""
    import mujoco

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
