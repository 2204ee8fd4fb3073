"""The physical plant: the true arm that the controller's motors drive (docs/robustness.md).

On the paper plant (the paper's eq. (16)) the controller's accelerations *are* the motion:
the virtual force acts on every joint, the passive ones included. On the physical plant the
loop splits in two. The controller, with the nominal parameters and the measured state,
computes the PSC accelerations q''_c (VSDM and admissibility test included) and commands
its motors

    u_A = (M_nom(q_m) q''_c + h_nom(q_m, q'_m))_A,

the actuated rows, which carry the active share of the virtual force. The true arm, with
its own parameters and true state, then moves by

    M(q) q'' + h(q, q') = B (sat(u_A) + w) - c q',

where B puts the motor torques on the actuated joints (nothing acts on a passive joint),
sat clips each motor at its torque limit, w is the torque noise and c the viscous friction
per joint. The measured state is the true one plus Gaussian noise.

Noise comes from a counter-based generator (:mod:`ua_env.physics.noise_stream`): every draw
is a hash (splitmix64) of the model's ``noise_seed``, the global step index and the
channel, so a rollout's noise does not depend on threads, on batch order or on which
rollouts ran before it. Each step's
noise is drawn once and held over its four RK4 stages.

The digital controller (``Model.sample_hold``, docs/robustness.md) samples once per step:
:func:`sample_measurement` keeps the last D + 1 measurements and hands the controller the
delayed one, :func:`digital_torques_into` passes its command through the motors' response
(:func:`respond`), and the torques are held over the step (:func:`plant_rk4_step`). Coulomb
friction and the torque pulses (drawn once per plant,
:func:`ua_env.physics.noise_stream.pulse_table`) act in :func:`plant_accelerations_into`, on
every engine.

:func:`integrate_plant` integrates the true arm alone under given motor torques, with the
same compiled acceleration code as the engine (the MuJoCo cross-check uses it); its step,
:func:`plant_rk4_step`, is also the open-loop engine's (:mod:`ua_env.physics.open_loop`).
"""

from __future__ import annotations

import math

import numpy as np

from ua_env.physics.dynamics import absolute_trig, bias_forces_into, mass_matrix_into
from ua_env.physics.jit import inline_kernel, kernel
from ua_env.physics.model import Model, make_workspace
from ua_env.physics.noise_stream import standard_normal
from ua_env.physics.rk4 import rk4_combine_into, rk4_stage_into, rk4_stage_time

__all__ = [
    "digital_torques_into",
    "draw_step_noise",
    "integrate_plant",
    "measured_state",
    "motor_torques_into",
    "plant_acceleration",
    "plant_accelerations_into",
    "plant_rk4_step",
    "respond",
    "sample_measurement",
    "saturate",
    "standard_normal",
]

@inline_kernel
def _scaled_draw(std, seed, step, channel):
    return std * standard_normal(seed, step, channel) if std > 0.0 else 0.0


def measured_state(state, step: int, q_noise: float, qd_noise: float, noise_seed: int):
    """What the controller measures of the true ``state`` ``[q, qdot]`` at global step
    ``step``: ``state`` plus the step's noise, the draws :func:`draw_step_noise` makes for
    the engine (channels 0 .. 2n - 1), so the same numbers the controller saw. A copy,
    float64; a zero standard deviation adds nothing (no draw)."""
    measured = np.array(state, dtype=np.float64)
    n = measured.shape[0] // 2
    seed, step = int(noise_seed), int(step)
    for i in range(n):
        if q_noise > 0.0:
            measured[i] += q_noise * standard_normal(seed, step, i)
        if qd_noise > 0.0:
            measured[n + i] += qd_noise * standard_normal(seed, step, n + i)
    return measured


@inline_kernel
def draw_step_noise(model, ws, step, n, m):
    """Fill ``ws.noise`` for step ``step``: channels 0..n-1 angles, n..2n-1 rates, then the
    m motors. A zero standard deviation gives exact zeros, without a draw."""
    seed = model.noise_seed
    for i in range(n):
        ws.noise[i] = _scaled_draw(model.q_noise, seed, step, i)
        ws.noise[n + i] = _scaled_draw(model.qd_noise, seed, step, n + i)
    for a in range(m):
        ws.noise[2 * n + a] = _scaled_draw(model.torque_noise, seed, step, 2 * n + a)


@inline_kernel
def saturate(u, limit):
    """u clipped to [-limit, limit] (limit may be inf)."""
    if u > limit:
        return limit
    if u < -limit:
        return -limit
    return u


@inline_kernel
def _commanded(model, ws, idx, n):
    """Motor ``idx``'s command (M_nom q''_c + h_nom)_a, a = model.active[idx]."""
    a = model.active[idx]
    u = ws.bias[a]
    for j in range(n):
        u += ws.mass[a, j] * ws.qdd[j]
    return u


@inline_kernel
def motor_torques_into(model, ws, n, m):
    """ws.motor = sat((M_nom q''_c + h_nom)_A) + torque noise.

    Needs the controller's evaluation in ``ws`` (``mass``, ``bias`` at the measured state,
    ``qdd`` = q''_c) and this step's ``ws.noise``.
    """
    for idx in range(m):
        u = _commanded(model, ws, idx, n)
        ws.motor[idx] = saturate(u, model.torque_limit[idx]) + ws.noise[2 * n + idx]


@inline_kernel
def sample_measurement(model, ws, step, x, n):
    """The digital controller's sensors at step ``step`` of the true state ``x``: store the
    measurement x + noise in ``ws.history`` and put the one of step max(step - D, 0) in
    ``ws.measured`` (D = ``model.delay_steps``). Needs this step's ``ws.noise``."""
    rows = model.delay_steps + 1
    slot = step % rows
    for i in range(2 * n):
        ws.history[slot, i] = x[i] + ws.noise[i]
    seen = max(step - model.delay_steps, 0) % rows
    for i in range(2 * n):
        ws.measured[i] = ws.history[seen, i]


@inline_kernel
def respond(model, ws, step, idx, command):
    """Motor ``idx``'s torque u_k = sat(u_{k-1} + k (command - u_{k-1})) at step ``step``
    (u_{-1} = 0; k = 1: the command itself), kept in ``ws.motor_prev`` as the next step's
    u_{k-1}. No noise: the caller adds it."""
    previous = 0.0 if step == 0 else ws.motor_prev[idx]
    r = model.torque_response
    u = command if r == 1.0 else previous + r * (command - previous)
    u = saturate(u, model.torque_limit[idx])
    ws.motor_prev[idx] = u
    return u


@inline_kernel
def digital_torques_into(model, ws, step, n, m):
    """ws.motor = u_k + torque noise, u_k the motors' response (:func:`respond`) to the
    command (M_nom q''_c + h_nom)_A of the controller's evaluation in ``ws``."""
    for idx in range(m):
        u = respond(model, ws, step, idx, _commanded(model, ws, idx, n))
        ws.motor[idx] = u + ws.noise[2 * n + idx]


@inline_kernel
def _external_torques(model, t, qd, rhs, n):
    """rhs -= the Coulomb friction tau_c sign(qdot) (exact sign, 0 at rest), rhs += the
    torque pulses at time ``t``. Reads nothing when both are off (the default)."""
    for i in range(n):
        c = model.coulomb[i]
        if c != 0.0:
            if qd[i] > 0.0:
                rhs[i] -= c
            elif qd[i] < 0.0:
                rhs[i] += c
    for p in range(model.pulse_time.shape[0]):
        for i in range(n):
            z = (t - model.pulse_time[p, i]) / model.pulse_width
            rhs[i] += model.pulse_amplitude[p, i] * math.exp(-0.5 * z * z)


@inline_kernel
def plant_accelerations_into(model, ws, x, t, n, m):
    """ws.plant_rhs = q'' of the true arm at the true state ``x`` and time ``t`` under
    torques ``ws.motor``.

    Solves M(q) q'' = B u - c q' - tau_c sign(q') + tau_pulse(t) - h(q, q') by Cholesky
    (M is symmetric positive definite); overwrites ``ws.cos_t``, ``ws.sin_t``, ``ws.omega``
    and ``ws.plant_mass``. A matrix that is not positive definite gives NaN, which the
    integrator rejects as "diverged".
    """
    qd = x[n:]
    mass = ws.plant_mass
    rhs = ws.plant_rhs
    absolute_trig(x, ws.cos_t, ws.sin_t, n)
    mass_matrix_into(model.plant_coupling, model.plant_inertias, ws.cos_t, ws.sin_t, mass, n)
    bias_forces_into(model.plant_coupling, ws.cos_t, ws.sin_t, qd, ws.omega, rhs, n)
    for i in range(n):
        rhs[i] = -rhs[i] - model.friction[i] * qd[i]
    _external_torques(model, t, qd, rhs, n)
    for idx in range(m):
        rhs[model.active[idx]] += ws.motor[idx]
    # Cholesky M = L L^T in the lower triangle, then L y = rhs and L^T q'' = y in place.
    for j in range(n):
        d = mass[j, j]
        for k in range(j):
            d -= mass[j, k] * mass[j, k]
        d = math.sqrt(d) if d > 0.0 else math.nan
        mass[j, j] = d
        for i in range(j + 1, n):
            s = mass[i, j]
            for k in range(j):
                s -= mass[i, k] * mass[j, k]
            mass[i, j] = s / d
    for i in range(n):
        s = rhs[i]
        for k in range(i):
            s -= mass[i, k] * rhs[k]
        rhs[i] = s / mass[i, i]
    for i in range(n - 1, -1, -1):
        s = rhs[i]
        for k in range(i + 1, n):
            s -= mass[k, i] * rhs[k]
        rhs[i] = s / mass[i, i]


@kernel
def _plant_acceleration(model, ws, x, t, torques, out, n, m):
    for idx in range(m):
        ws.motor[idx] = saturate(torques[idx], model.torque_limit[idx])
    plant_accelerations_into(model, ws, x, t, n, m)
    for i in range(n):
        out[i] = ws.plant_rhs[i]


@inline_kernel
def plant_rk4_step(model, ws, x, t, n, m):
    """One classic RK4 step of the true arm from (t, x) into ``ws.next_state``, the motor
    torques ``ws.motor`` held over its four stages (no controller: the open loop, and the
    digital controller's held torques)."""
    h = model.time_step
    stage = ws.stage
    slopes = ws.slopes
    for i in range(2 * n):
        stage[i] = x[i]
    for s in range(4):
        plant_accelerations_into(model, ws, stage, rk4_stage_time(t, h, s), n, m)
        for i in range(n):
            slopes[s, i] = stage[n + i]
            slopes[s, n + i] = ws.plant_rhs[i]
        if s < 3:
            rk4_stage_into(x, slopes, s, h, stage, 2 * n)
    rk4_combine_into(x, slopes, h, ws.next_state, 2 * n)


@kernel
def _integrate_plant(model, ws, x, torques, states, n, m):
    for i in range(2 * n):
        states[0, i] = x[i]
    for k in range(torques.shape[0]):
        for idx in range(m):
            ws.motor[idx] = saturate(torques[k, idx], model.torque_limit[idx])
        plant_rk4_step(model, ws, x, k * model.time_step, n, m)
        for i in range(2 * n):
            x[i] = ws.next_state[i]
            states[k + 1, i] = x[i]


def _checked_state(model: Model, state) -> np.ndarray:
    x = np.array(state, dtype=np.float64)
    if x.shape != (2 * model.n,) or not np.all(np.isfinite(x)):
        raise ValueError(
            f"state must be {2 * model.n} finite numbers [q, qdot], got shape {x.shape}"
        )
    return x


def plant_acceleration(model: Model, state, torques, t: float = 0.0) -> np.ndarray:
    """q'' (n,) of the true arm of ``model`` at ``state`` and time ``t`` [s] under motor
    ``torques`` (m,).

    The torques act on the actuated joints (``model.active``), saturated at the motor
    limits; the friction (viscous and Coulomb) and the torque pulses at ``t`` act, no
    noise. The compiled code of the engine's physical plant.
    """
    x = _checked_state(model, state)
    tau = np.asarray(torques, dtype=np.float64)
    if tau.shape != (model.m,) or not np.all(np.isfinite(tau)):
        raise ValueError(f"torques must be {model.m} finite numbers, got shape {tau.shape}")
    out = np.empty(model.n)
    _plant_acceleration(model, make_workspace(model), x, float(t), tau, out, model.n, model.m)
    return out


def integrate_plant(model: Model, state, torques) -> np.ndarray:
    """Integrate the true arm of ``model`` alone under the given motor torques.

    ``torques`` is (N, m): motor a's torque during RK4 step k (held over the step),
    saturated at ``model.torque_limit``; the passive joints are free. The plant feels its
    friction (viscous and Coulomb) and its torque pulses (step k at time k h) but no
    noise, no motor response, no controller and no virtual force; obstacles are ignored. The
    same compiled :func:`plant_accelerations_into` as the engine's physical plant runs,
    with the model's true parameters and time step h. Returns the states, (N + 1, 2n),
    row 0 the start ``state``. Works for either plant code.
    """
    n, m = model.n, model.m
    x = _checked_state(model, state)
    tau = np.ascontiguousarray(torques, dtype=np.float64)
    if tau.ndim != 2 or tau.shape[1] != m or not np.all(np.isfinite(tau)):
        raise ValueError(
            f"torques must be a finite (N, {m}) array, one torque per motor per step; "
            f"got shape {tau.shape}"
        )
    states = np.empty((tau.shape[0] + 1, 2 * n))
    _integrate_plant(model, make_workspace(model), x, tau, states, n, m)
    return states
