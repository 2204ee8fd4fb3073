"""The one physics core: closed-loop state derivative, RK4, and the step loop.

Every rollout in ua-env, whether driven by the env one switching interval at a time, by
:func:`ua_env.simulate` for a whole sequence, or by the batch engine for thousands of
sequences at once, runs :func:`advance`. It integrates the closed loop (PSC law, passive
dynamics, virtual force) with classic RK4, evaluating the PSC law and the virtual force at
every stage, and after each step

1. checks for divergence (a non-finite state, or a speed or angle error beyond the
   scenario's limits): the step is rejected and the rollout ends "diverged";
2. adds the step's cost e_k^T W e_k, e_k = x_k - x_d(t_k), to the energy of eq. (21);
3. measures the clearance of the new configuration; d_m <= 0 ends the rollout "collision"
   (the colliding step's cost is counted).

An inadmissible PSC at any stage ends the rollout "singular" before the step is taken. The
state array is only ever overwritten by an accepted step, so it never holds NaN.

That is the paper plant (``Model.plant``). On the physical plant (:mod:`ua_env.physics.plant`,
docs/robustness.md) each step first draws its noise; at every stage the controller evaluates
the measured state with the nominal model and the true arm moves under the motor torques it
commands, its clearance counting; nothing is reused from one step's end to the next step's
start. The digital controller (``Model.sample_hold``) runs once per step, at its start, on
the delayed measurement, and its motor torques are held over the step. Each plant runs
code compiled for it alone (:data:`_PHYSICAL_VARIANT`), chosen from the model's type.
"""

from __future__ import annotations

import math

import numpy as np

from ua_env.physics.controllers import actuated_torques_into, desired_motion_into, psc_accelerations
from ua_env.physics.dynamics import (
    absolute_trig,
    bias_forces_into,
    joint_positions_into,
    mass_matrix_into,
)
from ua_env.physics.jit import compiled_twin, inline_kernel, kernel, variant_namespace
from ua_env.physics.model import UNROLLED_SHAPES, Model, Workspace, make_workspace
from ua_env.physics.outcome import Outcome
from ua_env.physics.plant import (
    digital_torques_into,
    draw_step_noise,
    motor_torques_into,
    plant_accelerations_into,
    plant_rk4_step,
    sample_measurement,
)
from ua_env.physics.rk4 import rk4_combine_into, rk4_stage_into, rk4_stage_time
from ua_env.physics.vsdm import (
    add_virtual_force,
    joint_kinematics_into,
    min_clearance,
    true_min_clearance,
)

__all__ = [
    "action_mask",
    "admissible_into",
    "advance",
    "amplification",
    "clearance_at",
    "psc_amplification",
    "reported_clearance",
    "rk4_step",
    "rollout",
    "state_derivative",
    "step_cost",
]

RUNNING = Outcome.COMPLETED.value  # status 0: nothing went wrong (yet)
COLLISION = Outcome.COLLISION.value
SINGULAR = Outcome.SINGULAR.value
DIVERGED = Outcome.DIVERGED.value

#: Sentinel clearance of a scene without obstacles [m], inside the compiled core only:
#: :func:`reported_clearance` turns it into inf wherever a clearance leaves the core.
NO_OBSTACLE = 1e300

#: Whether the functions of this namespace are the physical plant's variant: False here,
#: True in :data:`_PHYSICAL_VARIANT` (see there), where the same source runs. numba
#: prunes a branch on a module constant before it inlines anything, so each variant
#: compiles only its own plant's code.
_PHYSICAL = False


@inline_kernel
def _copy(dst, src, size):
    """dst[:size] = src[:size] for 1-D arrays, without the temporary numba may allocate."""
    for i in range(size):
        dst[i] = src[i]


@inline_kernel
def _evaluate(model, ws, t, x, virtual_force, clearance, n):
    """Everything at (t, x) that does not depend on the PSC: M, h, q_d(t), Q_v.

    Returns the clearance of the configuration if the virtual force is on (its distance
    queries give it for nothing) or ``clearance`` asks for it, else NO_OBSTACLE; always
    NO_OBSTACLE without obstacles.
    """
    qd = x[n:]
    absolute_trig(x, ws.cos_t, ws.sin_t, n)
    mass_matrix_into(model.coupling, model.inertias, ws.cos_t, ws.sin_t, ws.mass, n)
    bias_forces_into(model.coupling, ws.cos_t, ws.sin_t, qd, ws.omega, ws.bias, n)
    desired_motion_into(model, t, ws.q_des, ws.qd_des, ws.qdd_des)
    for i in range(n):
        ws.force[i] = 0.0
    if model.obstacle_shape.shape[0] == 0:
        return NO_OBSTACLE
    if virtual_force:
        joint_kinematics_into(model, ws, qd, n)
        return add_virtual_force(model, ws, t, n)
    if clearance:
        joint_positions_into(model.lengths, ws.cos_t, ws.sin_t, ws.joints, n)
        return min_clearance(model, ws, t, n)
    return NO_OBSTACLE


@inline_kernel
def _controlled_point(model, ws, x, n):
    """The state the controller evaluates at the true state ``x``: ``x`` itself on the
    paper plant; on the physical plant the measured ``x + ws.noise`` (``ua_env.physics.plant``),
    written into ``ws.measured``."""
    if not _PHYSICAL:
        return x
    for i in range(2 * n):
        ws.measured[i] = x[i] + ws.noise[i]
    return ws.measured


@inline_kernel
def _physical_motion(model, ws, t, x, out, n, m):
    """The physical plant's xdot at the true state ``x`` once the controller has chosen its
    accelerations: the true arm moves under the motor torques they command."""
    motor_torques_into(model, ws, n, m)
    plant_accelerations_into(model, ws, x, t, n, m)
    for i in range(n):
        out[i] = x[n + i]
        out[n + i] = ws.plant_rhs[i]


@inline_kernel
def _state_derivative(model, ws, t, x, psc, virtual_force, out, evaluated, n, m):
    """:func:`state_derivative`; ``evaluated``: ``ws`` already holds :func:`_evaluate` at
    (t, x) (the paper plant only).

    Both plants go through the one call of :func:`_evaluate` and of the PSC law here: every
    call site of an inlined kernel is a copy of it for numba to type and lower, and those
    two are the largest (docs/performance.md, "Compile time")."""
    physical = _PHYSICAL
    seen = _controlled_point(model, ws, x, n)
    if physical or not evaluated:
        _evaluate(model, ws, t, seen, virtual_force, False, n)
    kappa = psc_accelerations(model, ws, psc, seen, seen[n:], n, m)
    if not kappa <= model.singularity_limit:  # also catches NaN
        return False
    if physical:
        _physical_motion(model, ws, t, x, out, n, m)
    else:
        for i in range(n):
            out[i] = x[n + i]
            out[n + i] = ws.qdd[i]
    return True


@kernel
def state_derivative(model, ws, t, x, psc, virtual_force, out):
    """out = xdot at (t, x) under PSC ``psc``. Returns False if the PSC is inadmissible.

    On the physical plant the controller sees x + ``ws.noise`` (zeros unless a step drew
    noise into it).
    """
    return _plant_state_derivative(model, ws, t, x, psc, virtual_force, out)


def _plant_state_derivative(model, ws, t, x, psc, virtual_force, out):
    return _state_derivative(model, ws, t, x, psc, virtual_force, out, False, model.n, model.m)


@compiled_twin(_plant_state_derivative)
def _state_derivative_of_plant(model, ws, t, x, psc, virtual_force, out):
    return _variant(model, "_plant_state_derivative")


@kernel
def psc_amplification(model, ws, t, x, psc):
    """kappa = ||M_PF^-1 M_PP||_inf of PSC ``psc`` at (t, x); see ``physics.controllers``."""
    _evaluate(model, ws, t, x, False, False, model.n)
    return psc_accelerations(model, ws, psc, x, x[model.n :], model.n, model.m)


@kernel
def admissible_into(model, ws, t, x, out):
    """out[c] = True where PSC c is admissible at (t, x)."""
    # M, h and q_d do not depend on the PSC: one evaluation serves every PSC's test.
    _evaluate(model, ws, t, x, False, False, model.n)
    for c in range(model.psc_controlled.shape[0]):
        kappa = psc_accelerations(model, ws, c, x, x[model.n :], model.n, model.m)
        out[c] = kappa <= model.singularity_limit


@inline_kernel
def _rk4_step(model, ws, t, x, psc, virtual_force, torque_out, evaluated, n, m):
    """:func:`rk4_step`; ``evaluated``: ``ws`` already holds :func:`_evaluate` at (t, x),
    the first stage. ``n`` and ``m`` as for :func:`_advance`, which inlines it: a call
    would pass the model and the workspace, some 300 machine words, at every step."""
    h = model.time_step
    stage = ws.stage
    slopes = ws.slopes
    _copy(stage, x, 2 * n)
    # One call site for the derivative keeps the compiled code small (it is inlined).
    for s in range(4):
        t_stage = rk4_stage_time(t, h, s)
        if not _state_derivative(
            model, ws, t_stage, stage, psc, virtual_force, slopes[s], evaluated and s == 0, n, m
        ):
            return False
        if s == 0 and torque_out.shape[0] > 0:
            if _PHYSICAL:
                _copy(torque_out, ws.motor, m)
            else:
                actuated_torques_into(model, ws, torque_out)
        if s < 3:
            rk4_stage_into(x, slopes, s, h, stage, 2 * n)
    rk4_combine_into(x, slopes, h, ws.next_state, 2 * n)
    return True


@inline_kernel
def _digital_step(model, ws, step, x, psc, virtual_force, torque_out, n, m):
    """One step ``step`` of the digital controller from the true state ``x`` into
    ``ws.next_state`` (docs/robustness.md, "The digital controller"): the controller runs
    once, at the step's start (its clock at t_k = k h), on the delayed measurement, and
    the motors' torques are held over the four RK4 stages. False if the PSC is
    inadmissible at the measured state. Needs this step's ``ws.noise``."""
    t = step * model.time_step
    sample_measurement(model, ws, step, x, n)
    _evaluate(model, ws, t, ws.measured, virtual_force, False, n)
    kappa = psc_accelerations(model, ws, psc, ws.measured, ws.measured[n:], n, m)
    if not kappa <= model.singularity_limit:  # also catches NaN
        return False
    digital_torques_into(model, ws, step, n, m)
    if torque_out.shape[0] > 0:
        _copy(torque_out, ws.motor, m)
    plant_rk4_step(model, ws, x, t, n, m)
    return True


@kernel
def rk4_step(model, ws, t, x, psc, virtual_force, torque_out):
    """One classic RK4 step of length h from (t, x) into ``ws.next_state``.

    ``torque_out`` (length m, or empty) receives the actuated torques at the step's start:
    tau_A = (M q'' + h - Q_v)_A on the paper plant, the delivered motor torques on the
    physical one. Returns False if the PSC was inadmissible at any stage.
    """
    return _plant_rk4_step(model, ws, t, x, psc, virtual_force, torque_out)


def _plant_rk4_step(model, ws, t, x, psc, virtual_force, torque_out):
    return _rk4_step(model, ws, t, x, psc, virtual_force, torque_out, False, model.n, model.m)


@compiled_twin(_plant_rk4_step)
def _rk4_step_of_plant(model, ws, t, x, psc, virtual_force, torque_out):
    return _variant(model, "_plant_rk4_step")


@inline_kernel
def reported_clearance(clearance):
    """A clearance as the core's users see it: inf for :data:`NO_OBSTACLE` (no obstacles).

    The one place the sentinel is converted: every result, info dict and episode array
    that reports a minimum clearance goes through this, from compiled code or from Python.
    """
    return math.inf if clearance >= NO_OBSTACLE else clearance


@inline_kernel
def clearance_at(model, ws, t, x):
    """Minimum link-obstacle signed distance of the configuration in ``x`` at time ``t``.

    On the physical plant: of the true arm (its own link lengths) and the true obstacles
    (``Model.plant_obstacle_offset``), as outcomes are judged.
    """
    if model.obstacle_shape.shape[0] == 0:
        return NO_OBSTACLE
    absolute_trig(x, ws.cos_t, ws.sin_t, model.n)
    if len(model.plant) > 0:  # the physical plant: a call to a kernel of its own
        joint_positions_into(model.plant_lengths, ws.cos_t, ws.sin_t, ws.joints, model.n)
        return true_min_clearance(model, ws, t, model.n)
    joint_positions_into(model.lengths, ws.cos_t, ws.sin_t, ws.joints, model.n)
    return min_clearance(model, ws, t, model.n)


@inline_kernel
def step_cost(model, ws, t_next, xn, n):
    """Eq. (21)'s cost of the state ``xn`` that a step ending at ``t_next`` reached, and
    whether that step diverged: ``(cost, runaway)``.

    cost = e^T W e with e = xn - x_d(t_next); runaway is True when some angle error exceeds
    ``limits.max_angle_error``, some rate error ``limits.max_speed``, or either is not
    finite. Every engine judges its steps by this (a runaway step is rejected, its cost not
    counted). Leaves x_d(t_next) in ``ws.q_des``, ``ws.qd_des``.
    """
    desired_motion_into(model, t_next, ws.q_des, ws.qd_des, ws.qdd_des)
    cost = 0.0
    runaway = False
    for i in range(n):
        eq = xn[i] - ws.q_des[i]
        ev = xn[n + i] - ws.qd_des[i]
        if not (abs(eq) <= model.max_angle_error and abs(ev) <= model.max_speed):
            runaway = True
        cost += model.weights[i] * eq * eq + model.weights[n + i] * ev * ev
    return cost, runaway


@kernel
def _advance(model, ws, x, step, psc, n_steps, virtual_force, states, clearances, torques, n, m):
    """:func:`advance` for an arm of ``n`` joints, ``m`` of them actuated.

    A compiled caller that passes constants for ``n`` and ``m`` gets a version of its own
    (numba compiles one per literal argument), in which they stay constants down to the
    inlined dynamics, so the compiler unrolls the loops over the joints.
    """
    h = model.time_step
    physical = _PHYSICAL
    record = states.shape[0] > 0
    energy = 0.0
    min_clear = NO_OBSTACLE
    done = 0
    status = RUNNING
    evaluated = False
    for j in range(n_steps):
        k = step + j
        torque_row = torques[k] if record else torques[:0, 0]
        if physical:
            draw_step_noise(model, ws, k, n, m)
        if physical and model.sample_hold:
            accepted = _digital_step(model, ws, k, x, psc, virtual_force, torque_row, n, m)
        else:
            accepted = _rk4_step(model, ws, k * h, x, psc, virtual_force, torque_row, evaluated,
                                 n, m)  # fmt: skip
        if not accepted:
            status = SINGULAR
            break
        t_next = (k + 1) * h
        cost, runaway = step_cost(model, ws, t_next, ws.next_state, n)
        if runaway:
            status = DIVERGED
            break
        _copy(x, ws.next_state, 2 * n)
        energy += cost
        done += 1
        if physical:
            # The true arm's clearance; the controller evaluates the next (measured) state
            # afresh, so there is nothing to reuse.
            clear = clearance_at(model, ws, t_next, x)
        else:
            # Evaluate the new state in full: the clearance check needs its distance
            # queries, and the rest (M, h, Q_v) is the first RK4 stage of the next step,
            # which reuses it.
            clear = _evaluate(model, ws, t_next, x, virtual_force, True, n)
            evaluated = True
        min_clear = min(min_clear, clear)
        if record:
            _copy(states[k + 1], x, 2 * n)
            clearances[k + 1] = clear
        if clear <= 0.0:
            status = COLLISION
            break
    return status, energy, done, min_clear


@kernel
def advance(model, ws, x, step, psc, n_steps, virtual_force, states, clearances, torques):
    """Run up to ``n_steps`` steps of PSC ``psc`` from global step index ``step``.

    ``x`` (2n) is updated in place with every accepted step. ``states`` (N+1, 2n),
    ``clearances`` (N+1,) and ``torques`` (N, m) record step k's results in row k + 1 (k for
    torques) when they have rows; pass arrays with zero rows to record nothing.

    Returns ``(status, energy, steps_done, min_clear)``: status 0 if all steps ran, else the
    :class:`~ua_env.physics.outcome.Outcome` value that ended the run; the energy and the minimum
    clearance of the steps that were accepted.

    The paper's arm (3 joints, 2 actuated) runs machine code compiled with n and m as
    constants, in which every loop over the joints is unrolled: about twice as fast. It is
    compiled from the same source as the general case and gives the same numbers to the
    last bit (``tests/test_integrator_paths.py``). Which of the two a model runs is read
    from its type (``Model.unrolled``), so numba compiles only that one: the other, which
    a runtime test would make it compile too, costs a cold start as much again. So is
    the plant (``Model.plant``): a paper model runs code without any of the physical
    plant's (:data:`_PHYSICAL_VARIANT`).
    """
    return _shaped_advance(
        model, ws, x, step, psc, n_steps, virtual_force, states, clearances, torques
    )


def _shaped_advance(model, ws, x, step, psc, n_steps, virtual_force, states, clearances,
                    torques):  # fmt: skip
    """:func:`_advance` with the model's own n and m (compiled: see :func:`_shaped`)."""
    return _advance(model, ws, x, step, psc, n_steps, virtual_force, states, clearances,
                    torques, model.n, model.m)  # fmt: skip


def _unrolled_advance(model, ws, x, step, psc, n_steps, virtual_force, states, clearances,
                      torques):  # fmt: skip
    return _advance(model, ws, x, step, psc, n_steps, virtual_force, states, clearances,
                    torques, 3, 2)  # fmt: skip


@compiled_twin(_shaped_advance, inline="always")
def _shaped(model, ws, x, step, psc, n_steps, virtual_force, states, clearances, torques):
    """In compiled code, :func:`_shaped_advance` for a model type whose ``unrolled`` holds
    the paper's shape (3, 2) passes n and m as constants (numba compiles a version of
    ``_advance`` per literal argument); any other model type passes its fields. Either
    of the model's plant (:func:`_variant`)."""
    unrolled = model.types[model.fields.index("unrolled")]
    if len(unrolled) == 0:
        return _variant(model, "_shaped_advance")
    assert (3, 2) in UNROLLED_SHAPES and len(UNROLLED_SHAPES) == 1  # the one shape written here
    return _variant(model, "_unrolled_advance")


@kernel
def rollout(model, ws, sequence, virtual_force, x, states, clearances, torques):
    """Play a whole PSC ``sequence`` (one index per switching interval) from the start.

    ``x`` ends as the last accepted state. Recording arrays as in :func:`advance` (row 0 gets
    the start). Returns ``(status, energy, steps_done, min_clear)`` for the whole rollout.
    """
    _copy(x, model.start, x.shape[0])
    min_clear = clearance_at(model, ws, 0.0, x)
    if states.shape[0] > 0:
        _copy(states[0], x, x.shape[0])
        clearances[0] = min_clear
    energy = 0.0
    # An int64 from the start: numba would otherwise type the first advance() call with the
    # literal 0 and compile a second copy of advance for it.
    steps = np.int64(0)
    status = RUNNING
    for interval in range(model.n_intervals):
        status, e, done, clear = advance(
            model,
            ws,
            x,
            steps,
            sequence[interval],
            model.steps_per_interval,
            virtual_force,
            states,
            clearances,
            torques,
        )
        energy += e
        steps += done
        min_clear = min(min_clear, clear)
        if status != RUNNING:
            break
    return status, energy, steps, min_clear


# The physical plant's variant ---------------------------------------------------------

#: The functions above that read :data:`_PHYSICAL`, the inlined kernels on the way to
#: them and the wrappers that call them, with their decorators.
_PLANT_DEPENDENT = {
    "_controlled_point": inline_kernel,
    "_state_derivative": inline_kernel,
    "_rk4_step": inline_kernel,
    "_advance": kernel,
    "_plant_state_derivative": None,
    "_plant_rk4_step": None,
    "_shaped_advance": None,
    "_unrolled_advance": None,
}


#: A namespace in which the functions of :data:`_PLANT_DEPENDENT` are compiled again from
#: their own source with ``_PHYSICAL = True``, calling each other's variant
#: (:func:`~ua_env.physics.jit.variant_namespace`). One source serves both plants, as it
#: did when it tested ``model.plant`` at run time; but numba types and inlines both
#: branches of such a test, so every rollout compiled the physical plant's code too (its
#: noise, digital controller, motors and true arm: more than half of a cold compile of the
#: paper plant's, docs/performance.md, "Compile time").
_PHYSICAL_VARIANT = variant_namespace(globals(), _PLANT_DEPENDENT, "physical", _PHYSICAL=True)


def _variant(model, name):
    """For numba's type of a model, this module's function ``name`` (the paper plant) or
    its variant in :data:`_PHYSICAL_VARIANT` (``Model.plant`` not empty)."""
    plant = model.types[model.fields.index("plant")]
    return _PHYSICAL_VARIANT[name] if len(plant) else globals()[name]


# Python wrappers for users and tests -------------------------------------------------


def amplification(model: Model, state, psc: int, ws: Workspace | None = None) -> float:
    """kappa of PSC ``psc`` at ``state`` (no virtual force); see ``physics.controllers``."""
    ws = make_workspace(model) if ws is None else ws
    return float(psc_amplification(model, ws, 0.0, np.asarray(state, dtype=np.float64), psc))


def action_mask(model: Model, state, t: float = 0.0, ws: Workspace | None = None) -> np.ndarray:
    """Boolean mask of the PSCs admissible at ``state`` and time ``t`` (True = allowed)."""
    ws = make_workspace(model) if ws is None else ws
    out = np.zeros(model.psc_controlled.shape[0], dtype=np.bool_)
    admissible_into(model, ws, t, np.asarray(state, dtype=np.float64), out)
    return out
