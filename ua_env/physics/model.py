"""A scenario compiled to flat arrays: what the numba kernels read.

:func:`compile_model` turns a :class:`~ua_env.scenarios.scenario.Scenario` into a :class:`Model`, a
named tuple of numbers and numpy arrays that numba passes by reference into compiled code.
:func:`make_workspace` allocates the scratch arrays one rollout needs, so that the inner
loop allocates nothing. Every consumer (the env, :func:`ua_env.simulate`, the batch engine)
goes through these two functions.
"""

from __future__ import annotations

import functools
from itertools import combinations
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ua_env.physics.dynamics import coupling_matrix
from ua_env.physics.jit import allocating_kernel
from ua_env.scenarios.parts import Circle, Polygon, Segment

if TYPE_CHECKING:  # the physics core reads a Scenario's fields; it never builds one.
    from ua_env.scenarios.definition import Scenario

__all__ = [
    "FORCE_MODEL_JACOBIAN",
    "FORCE_MODEL_PAPER",
    "Model",
    "NOMINAL_QUINTIC",
    "NOMINAL_SETPOINT",
    "SHAPE_CIRCLE",
    "SHAPE_POLYGON",
    "SHAPE_SEGMENT",
    "Workspace",
    "compile_model",
    "make_workspace",
    "model_for",
    "psc_subsets",
]

# Integer codes that the compiled code branches on.
SHAPE_CIRCLE, SHAPE_SEGMENT, SHAPE_POLYGON = 0, 1, 2
MOTION_STATIC, MOTION_LINEAR, MOTION_PERIODIC = 0, 1, 2
NOMINAL_SETPOINT, NOMINAL_QUINTIC = 0, 1
FORCE_MODEL_JACOBIAN, FORCE_MODEL_PAPER = 0, 1

_MOTION_CODES = {"static": MOTION_STATIC, "linear": MOTION_LINEAR, "periodic": MOTION_PERIODIC}


class Model(NamedTuple):
    """A scenario as arrays. Shapes use n joints, m actuators, p = n - m, P PSCs, O obstacles."""

    n: int
    m: int
    lengths: np.ndarray  # (n,) [m]
    inertias: np.ndarray  # (n,) [kg m^2]
    coupling: np.ndarray  # (n, n) the matrix A [kg m^2]
    passive: np.ndarray  # (p,) int, passive joint indices
    active: np.ndarray  # (m,) int, actuated joint indices
    nearest_passive: np.ndarray  # (n,) int, for the paper's force model: link -> passive joint
    psc_controlled: np.ndarray  # (P, m) int, coordinates S each PSC controls
    psc_free: np.ndarray  # (P, p) int, the coordinates F left free
    kv: np.ndarray  # (n,) [1/s]
    kp: np.ndarray  # (n,) [1/s^2]
    singularity_limit: float
    nominal: int
    nominal_duration: float  # [s]
    start: np.ndarray  # (2n,)
    goal: np.ndarray  # (2n,)
    weights: np.ndarray  # (2n,)
    max_speed: float  # [rad/s]
    max_angle_error: float  # [rad]
    sensing_range: float  # [m]
    danger_distance: float  # d_r [m]
    stiffness: float  # k_i
    damping: float  # k_p
    force_model: int
    obstacle_shape: np.ndarray  # (O,) int
    obstacle_geometry: np.ndarray  # (O, 5): circle (cx, cy, R); segment (ax, ay, bx, by, r)
    obstacle_vertices: np.ndarray  # (O, V, 2) polygon vertices, counter-clockwise
    obstacle_vertex_count: np.ndarray  # (O,) int
    obstacle_motion: np.ndarray  # (O,) int
    obstacle_motion_params: np.ndarray  # (O, 5): (vx, vy) or (ax, ay, frequency, phase)
    time_step: float  # h [s]
    n_steps: int  # N
    steps_per_interval: int
    n_intervals: int  # K
    step_cost_bound: float  # bound on e^T W e for any state that has not diverged


class Workspace(NamedTuple):
    """Scratch arrays for one rollout (one thread). Contents between calls are meaningless."""

    cos_t: np.ndarray  # (n,)
    sin_t: np.ndarray  # (n,)
    omega: np.ndarray  # (n,)
    mass: np.ndarray  # (n, n)
    bias: np.ndarray  # (n,)
    force: np.ndarray  # (n,) virtual generalized force Q_v
    qdd: np.ndarray  # (n,)
    q_des: np.ndarray  # (n,)
    qd_des: np.ndarray  # (n,)
    qdd_des: np.ndarray  # (n,)
    joints: np.ndarray  # (n+1, 2) joint positions
    joint_vel: np.ndarray  # (n+1, 2) joint velocities
    block: np.ndarray  # (p, 2p+1) augmented passive-block system [M_PF | M_PP | rhs]
    slopes: np.ndarray  # (4, 2n) the RK4 slopes k1..k4
    stage: np.ndarray  # (2n,) RK4 stage state
    next_state: np.ndarray  # (2n,)


def psc_subsets(n: int, m: int) -> list[tuple[int, ...]]:
    """The controlled coordinate sets S of all C(n, m) PSCs, in lexicographic order.

    >>> psc_subsets(3, 2)
    [(0, 1), (0, 2), (1, 2)]
    """
    return list(combinations(range(n), m))


def _nearest_passive(n: int, passive: tuple[int, ...]) -> np.ndarray:
    """For each link i, the passive joint that eq. (18) loads: its own proximal joint if
    that is passive, else the passive joint nearest to it (the proximal one on a tie)."""
    return np.array(
        [min(passive, key=lambda j: (abs(j - i), j > i)) for i in range(n)], dtype=np.int64
    )


def compile_model(scenario: Scenario) -> Model:
    """Flatten ``scenario`` into the arrays the compiled kernels read."""
    arm = scenario.arm
    n = arm.n_joints
    passive = arm.passive
    active = arm.active
    subsets = psc_subsets(n, len(active))
    free = [tuple(i for i in range(n) if i not in s) for s in subsets]

    obstacles = scenario.obstacles
    count = len(obstacles)
    max_vertices = max([len(o.vertices) for o in obstacles if isinstance(o, Polygon)] + [1])
    shape = np.zeros(count, dtype=np.int64)
    geometry = np.zeros((count, 5))
    vertices = np.zeros((count, max_vertices, 2))
    vertex_count = np.zeros(count, dtype=np.int64)
    motion = np.zeros(count, dtype=np.int64)
    motion_params = np.zeros((count, 5))
    for i, obstacle in enumerate(obstacles):
        if isinstance(obstacle, Circle):
            shape[i] = SHAPE_CIRCLE
            geometry[i, :3] = (*obstacle.center, obstacle.radius)
        elif isinstance(obstacle, Segment):
            shape[i] = SHAPE_SEGMENT
            geometry[i] = (*obstacle.a, *obstacle.b, obstacle.radius)
        else:
            shape[i] = SHAPE_POLYGON
            vertex_count[i] = len(obstacle.vertices)
            vertices[i, : vertex_count[i]] = obstacle.vertices
        mo = obstacle.motion
        motion[i] = _MOTION_CODES[mo.kind]
        if mo.kind == "linear":
            motion_params[i, :2] = mo.velocity
        elif mo.kind == "periodic":
            motion_params[i, :4] = (*mo.amplitude, mo.frequency, mo.phase)

    weights = np.asarray(scenario.weights, dtype=np.float64)
    limits = scenario.limits
    step_cost_bound = float(
        weights[:n].sum() * limits.max_angle_error**2 + weights[n:].sum() * limits.max_speed**2
    )
    controller = scenario.controller
    vsdm = scenario.vsdm
    return Model(
        n=n,
        m=len(active),
        lengths=np.asarray(arm.lengths, dtype=np.float64),
        inertias=np.asarray(arm.inertias, dtype=np.float64),
        coupling=coupling_matrix(arm.masses, arm.lengths, arm.com),
        passive=np.asarray(passive, dtype=np.int64),
        active=np.asarray(active, dtype=np.int64),
        nearest_passive=_nearest_passive(n, passive),
        psc_controlled=np.asarray(subsets, dtype=np.int64).reshape(len(subsets), len(active)),
        psc_free=np.asarray(free, dtype=np.int64).reshape(len(subsets), n - len(active)),
        kv=np.asarray(controller.kv, dtype=np.float64),
        kp=np.asarray(controller.kp, dtype=np.float64),
        singularity_limit=float(controller.singularity_limit),
        nominal=NOMINAL_QUINTIC if controller.nominal == "quintic" else NOMINAL_SETPOINT,
        nominal_duration=float(controller.nominal_duration or scenario.horizon),
        start=np.asarray(scenario.start, dtype=np.float64),
        goal=np.asarray(scenario.goal, dtype=np.float64),
        weights=weights,
        max_speed=float(limits.max_speed),
        max_angle_error=float(limits.max_angle_error),
        sensing_range=float(limits.sensing_range),
        danger_distance=float(vsdm.danger_distance),
        stiffness=float(vsdm.stiffness),
        damping=float(vsdm.damping),
        force_model=FORCE_MODEL_PAPER if vsdm.model == "paper" else FORCE_MODEL_JACOBIAN,
        obstacle_shape=shape,
        obstacle_geometry=geometry,
        obstacle_vertices=vertices,
        obstacle_vertex_count=vertex_count,
        obstacle_motion=motion,
        obstacle_motion_params=motion_params,
        time_step=float(scenario.time_step),
        n_steps=scenario.n_steps,
        steps_per_interval=scenario.steps_per_interval,
        n_intervals=scenario.n_intervals,
        step_cost_bound=step_cost_bound,
    )


@functools.lru_cache(maxsize=64)
def _cached_model(scenario: Scenario) -> Model:
    return compile_model(scenario)


def model_for(scenario: Scenario | str | Path) -> tuple[Scenario, Model]:
    """The scenario (loaded if a name or a path) and its compiled model, cached per scenario.

    Scenarios are frozen and hashable, so every env, batch and solver of one scenario shares
    one :class:`Model`; the kernels' types do not depend on the number of obstacles, so a
    new layout compiles no code either.
    """
    # Imported here: loading files is the scenario package's job (and brings pymunk), which
    # importing the physics core should not.
    from ua_env.scenarios.toml_io import load_scenario

    scenario = load_scenario(scenario)
    return scenario, _cached_model(scenario)


@allocating_kernel
def make_workspace(model: Model) -> Workspace:
    """Allocate the scratch arrays for one rollout of ``model``.

    Compiled, so that the batch engine's threads can each allocate their own.
    """
    n, m = model.n, model.m
    p = n - m
    return Workspace(
        cos_t=np.zeros(n),
        sin_t=np.zeros(n),
        omega=np.zeros(n),
        mass=np.zeros((n, n)),
        bias=np.zeros(n),
        force=np.zeros(n),
        qdd=np.zeros(n),
        q_des=np.zeros(n),
        qd_des=np.zeros(n),
        qdd_des=np.zeros(n),
        joints=np.zeros((n + 1, 2)),
        joint_vel=np.zeros((n + 1, 2)),
        block=np.zeros((p, 2 * p + 1)),
        slopes=np.zeros((4, 2 * n)),
        stage=np.zeros(2 * n),
        next_state=np.zeros(2 * n),
    )
