"""A scenario compiled to flat arrays: what the numba kernels read.

:func:`compile_model` turns a :class:`~ua_env.scenarios.scenario.Scenario` into a :class:`Model`, a
named tuple of numbers and numpy arrays that numba passes by reference into compiled code.
:func:`make_workspace` allocates the scratch arrays one rollout needs, so that the inner
loop allocates nothing. Every consumer (the env, :func:`ua_env.simulate`, the batch engine)
goes through these two functions.
"""

from __future__ import annotations

import functools
import math
from dataclasses import fields
from itertools import combinations
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ua_env.physics.dynamics import coupling_matrix
from ua_env.physics.jit import allocating_kernel
from ua_env.physics.noise_stream import pulse_fields
from ua_env.scenarios.parts import Circle, Polygon, Segment
from ua_env.scenarios.plant import Disturbances

if TYPE_CHECKING:  # the physics core reads a Scenario's fields; it never builds one.
    from ua_env.scenarios.definition import Scenario
    from ua_env.scenarios.parts import Obstacle

__all__ = [
    "FORCE_MODEL_JACOBIAN",
    "FORCE_MODEL_PAPER",
    "Disturbances",
    "Model",
    "NOMINAL_QUINTIC",
    "NOMINAL_SETPOINT",
    "PLANT_PAPER",
    "PLANT_PHYSICAL",
    "SHAPE_CIRCLE",
    "SHAPE_POLYGON",
    "SHAPE_SEGMENT",
    "UNROLLED_SHAPES",
    "Workspace",
    "compile_model",
    "compile_obstacles",
    "make_workspace",
    "model_for",
    "sized_workspace",
    "psc_subsets",
    "with_obstacles",
]

# Integer codes that the compiled code branches on (and the plant's tuples).
SHAPE_CIRCLE, SHAPE_SEGMENT, SHAPE_POLYGON = 0, 1, 2
MOTION_STATIC, MOTION_LINEAR, MOTION_PERIODIC = 0, 1, 2
NOMINAL_SETPOINT, NOMINAL_QUINTIC = 0, 1
FORCE_MODEL_JACOBIAN, FORCE_MODEL_PAPER = 0, 1
#: ``Model.plant`` of the paper plant and of the physical one: tuples, since a tuple's length
#: is part of its numba type, so the plant is chosen when numba types a call, as the arm
#: shape is (``Model.unrolled``), and a paper model compiles none of the physical code.
PLANT_PAPER, PLANT_PHYSICAL = (), (1,)

#: Arm shapes (joints, actuated joints) whose kernels get machine code of their own, with
#: the shape as constants (every loop over the joints unrolled; docs/performance.md): the
#: paper's arm.
UNROLLED_SHAPES = ((3, 2),)

_MOTION_CODES = {"static": MOTION_STATIC, "linear": MOTION_LINEAR, "periodic": MOTION_PERIODIC}


class Model(NamedTuple):
    """A scenario as arrays. Shapes use n joints, m actuators, p = n - m, P PSCs, O obstacles."""

    n: int
    m: int
    #: ``(n, m)`` for an arm shape whose kernels run with n and m as compile-time constants
    #: (:data:`UNROLLED_SHAPES`), else ``()``. A tuple's length is part of its numba type, so
    #: this puts the choice in the model's *type*: numba compiles only the variant a model
    #: of that type runs (:func:`ua_env.physics.integrator.advance`), not both.
    unrolled: tuple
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
    goal_tolerance: float  # the largest final angle error that reaches the goal [rad]
    # The plant (docs/robustness.md). Everything above is the controller's (nominal) model;
    # the "plant_" arrays are the true arm's, equal to the nominal ones unless
    # compile_model was given a separate true plant. The paper plant reads none of these.
    plant: tuple  # PLANT_PAPER or PLANT_PHYSICAL (a type-level choice, like unrolled)
    plant_lengths: np.ndarray  # (n,) [m]
    plant_inertias: np.ndarray  # (n,) [kg m^2]
    plant_coupling: np.ndarray  # (n, n) [kg m^2]
    friction: np.ndarray  # (n,) viscous friction per joint [N m s/rad]
    torque_limit: np.ndarray  # (m,) motor saturation [N m], inf = none
    q_noise: float  # std of the measurement noise on q [rad]
    qd_noise: float  # std of the measurement noise on qdot [rad/s]
    torque_noise: float  # std of the torque noise per motor [N m]
    noise_seed: int  # the counter-based noise stream's seed
    # (O, 2) [m]: where each true obstacle lies relative to the one the controller knows;
    # the true arm's clearance and collisions are judged against the shifted obstacles.
    plant_obstacle_offset: np.ndarray
    # The digital controller, pulses and Coulomb friction (docs/robustness.md, "The digital
    # controller"); the defaults (False, 0, 1, zeros, no pulses) change nothing.
    sample_hold: bool  # the controller runs once per step, its torques held over it
    delay_steps: int  # D: the controller of step k sees the measurement of step k - D
    torque_response: float  # k of u_k = u_{k-1} + k (u_cmd - u_{k-1})
    coulomb: np.ndarray  # (n,) Coulomb friction per joint [N m]
    pulse_time: np.ndarray  # (P, n) pulse p's centre on joint i [s]
    pulse_amplitude: np.ndarray  # (P, n) its signed peak torque [N m]
    pulse_width: float  # every pulse's standard deviation in time [s]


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
    # The physical plant's scratch (docs/robustness.md).
    noise: np.ndarray  # (2n + m,) this step's measurement noise (q, qdot), then torque noise
    measured: np.ndarray  # (2n,) the state the controller sees at the current stage
    motor: np.ndarray  # (m,) the torques the motors deliver at the current stage
    plant_mass: np.ndarray  # (n, n) the true M(q), factorised in place
    plant_rhs: np.ndarray  # (n,) right-hand side, then the true accelerations
    # The digital controller's memory, carried from one step to the next (reset at step 0).
    history: np.ndarray  # (D + 1, 2n) the last D + 1 measured states, step k in row k % (D + 1)
    motor_prev: np.ndarray  # (m,) u_{k-1}, the motors' last torque before noise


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


#: The arm's physical parameters, the only part of a true plant that may differ from the
#: controller's nominal scenario.
_PHYSICAL_ARM_FIELDS = ("masses", "lengths", "com", "inertias")


def _check_true_plant(scenario: Scenario, plant: Scenario) -> None:
    """A true plant must be the nominal scenario with other arm parameters, nothing else."""
    for f in fields(type(scenario)):
        if f.name in ("name", "description", "arm"):
            continue
        if getattr(plant, f.name) != getattr(scenario, f.name):
            raise ValueError(
                f"the true plant differs from the nominal scenario in {f.name!r}: only the arm's "
                f"{', '.join(_PHYSICAL_ARM_FIELDS)} may differ"
            )
    if plant.arm.passive != scenario.arm.passive:
        raise ValueError(
            f"the true plant's passive joints {list(plant.arm.passive)} differ from the "
            f"nominal {list(scenario.arm.passive)}"
        )


def compile_model(
    scenario: Scenario,
    *,
    plant: Scenario | None = None,
    disturbances: Disturbances | None = None,
) -> Model:
    """Flatten ``scenario`` into the arrays the compiled kernels read.

    ``scenario`` is what the controller knows: its PSC law, VSDM and admissibility test use
    these (nominal) parameters. On the physical plant (``scenario.plant == "physical"``) the
    arm that moves may differ: ``plant`` is the true arm's scenario (the nominal one with
    other masses, lengths, centres of mass or inertias; anything else differing is a
    ``ValueError``), ``disturbances`` adds friction, noise, the digital controller, pulses
    (default: the scenario's own ``[disturbances]``, which adds nothing unless given). The
    true arm defaults to the nominal one. The paper plant has no separate true arm, so it takes
    neither (``ValueError``). See docs/robustness.md.
    """
    disturbances = scenario.disturbances if disturbances is None else disturbances
    if plant is None:
        plant = scenario
    else:
        _check_true_plant(scenario, plant)
    physical = scenario.plant_spec.is_physical
    if not physical and (plant.arm != scenario.arm or not disturbances.is_zero):
        raise ValueError(
            "the paper plant has no separate true arm, friction or noise: give them to a "
            "scenario with plant = 'physical'"
        )
    true_arm = plant.arm
    n = scenario.arm.n_joints
    return Model(
        **_controller_fields(scenario),
        plant=PLANT_PHYSICAL if physical else PLANT_PAPER,
        plant_lengths=np.asarray(true_arm.lengths, dtype=np.float64),
        plant_inertias=np.asarray(true_arm.inertias, dtype=np.float64),
        plant_coupling=coupling_matrix(true_arm.masses, true_arm.lengths, true_arm.com),
        torque_limit=np.asarray(
            scenario.limits.torque or (math.inf,) * len(scenario.arm.active), dtype=np.float64
        ),
        **disturbances.model_fields(n, len(scenario.obstacles), scenario.time_step),
        **pulse_fields(disturbances.seed, disturbances.pulse_count, disturbances.pulse_amplitude,
                       disturbances.pulse_width, n, scenario.horizon),  # fmt: skip
    )


def compile_obstacles(obstacles: tuple[Obstacle, ...]) -> dict[str, np.ndarray]:
    """The obstacle fields of a :class:`Model` of ``obstacles`` (the true obstacle offsets
    zero), by name: what :func:`compile_model` writes for them, and all that differs
    between two layouts of one scenario (:mod:`ua_env.physics.model_batch`)."""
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
    return {
        "obstacle_shape": shape,
        "obstacle_geometry": geometry,
        "obstacle_vertices": vertices,
        "obstacle_vertex_count": vertex_count,
        "obstacle_motion": motion,
        "obstacle_motion_params": motion_params,
        "plant_obstacle_offset": np.zeros((count, 2)),
    }


def with_obstacles(model: Model, obstacles: tuple[Obstacle, ...]) -> Model:
    """``model`` with ``obstacles`` in place of its own: field for field the compiled model
    of the same scenario with those obstacles (a layout of it), without compiling the rest
    again. A randomised env draws a layout at every reset (docs/rl.md, "Training
    throughput")."""
    return model._replace(**compile_obstacles(obstacles))


def _controller_fields(scenario: Scenario) -> dict:
    """The controller's part of the model (every field but the plant's), by name; the
    obstacles' fields are the known obstacles'."""
    arm = scenario.arm
    n = arm.n_joints
    passive = arm.passive
    active = arm.active
    subsets = psc_subsets(n, len(active))
    free = [tuple(i for i in range(n) if i not in s) for s in subsets]

    weights = np.asarray(scenario.weights, dtype=np.float64)
    limits = scenario.limits
    step_cost_bound = float(
        weights[:n].sum() * limits.max_angle_error**2 + weights[n:].sum() * limits.max_speed**2
    )
    controller = scenario.controller
    vsdm = scenario.vsdm
    out = dict(
        n=n,
        m=len(active),
        unrolled=(n, len(active)) if (n, len(active)) in UNROLLED_SHAPES else (),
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
        **compile_obstacles(scenario.obstacles),
        time_step=float(scenario.time_step),
        n_steps=scenario.n_steps,
        steps_per_interval=scenario.steps_per_interval,
        n_intervals=scenario.n_intervals,
        step_cost_bound=step_cost_bound,
        goal_tolerance=float(scenario.goal_tolerance),
    )
    # the plant's offsets of the true obstacles are the disturbances' (compile_model)
    del out["plant_obstacle_offset"]
    return out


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
    return sized_workspace(model, model.delay_steps + 1)


@allocating_kernel
def sized_workspace(model: Model, history_rows: int) -> Workspace:
    """:func:`make_workspace` with room for ``history_rows`` measured states (at least the
    delay in steps + 1 of every model it serves: a batch's rows may differ in delay)."""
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
        noise=np.zeros(2 * n + m),
        measured=np.zeros(2 * n),
        motor=np.zeros(m),
        plant_mass=np.zeros((n, n)),
        plant_rhs=np.zeros(n),
        history=np.zeros((history_rows, 2 * n)),
        motor_prev=np.zeros(m),
    )
