"""The open-loop engine: the true arm driven by given motor torques, judged as every rollout.

The closed loop (:func:`ua_env.physics.integrator.advance`) computes its motor torques from a
PSC at every RK4 stage. Here the torques are given instead, one row per RK4 step, held over
its four stages, and the arm moves as on the physical plant (docs/robustness.md): the
motors act on the actuated joints only, saturated at ``Model.torque_limit``, plus the
model's torque noise; nothing acts on a passive joint; no virtual force, no controller.
With the digital controller's settings (``Model.sample_hold``) the given torques are the
motors' commands and pass through their response (:func:`~ua_env.physics.plant.respond`);
a measurement delay has nothing to act on (no feedback). Coulomb friction and torque
pulses act as on every engine.
The motion is :func:`ua_env.physics.plant.plant_rk4_step`, the engine's own, and each step
is judged by the engine's rules: :func:`~ua_env.physics.integrator.step_cost` (eq. (21) and
the divergence limits), then the true arm's clearance
(:func:`~ua_env.physics.integrator.clearance_at`), a contact ending the run "collision".
No step can be "singular": no PSC is active.

:func:`ua_env.simulate_torques` plays a whole torque sequence through :func:`drive`, and the
torque env (:mod:`ua_env.envs.torque_env`) one control period at a time.
"""

from __future__ import annotations

from ua_env.physics.integrator import (
    COLLISION,
    DIVERGED,
    NO_OBSTACLE,
    RUNNING,
    clearance_at,
    step_cost,
)
from ua_env.physics.jit import kernel
from ua_env.physics.plant import draw_step_noise, plant_rk4_step, respond, saturate

__all__ = ["drive"]


@kernel
def drive(model, ws, x, step, torques, n_steps, states, clearances):
    """Run up to ``n_steps`` RK4 steps from global step index ``step``, step ``step + j``
    under the motor torques ``torques[j]`` (an (n_steps, m) array, or one row, (1, m),
    held over all of them).

    ``x`` (2n) is updated in place with every accepted step. ``states`` (N+1, 2n) and
    ``clearances`` (N+1,) record step k's result in row k + 1 when they have rows (zero
    rows: nothing recorded), as :func:`~ua_env.physics.integrator.advance` does.

    Returns ``(status, energy, steps_done, min_clear)`` as ``advance`` does: status 0 if
    all steps ran, else the :class:`~ua_env.physics.outcome.Outcome` value (collision or
    diverged) that ended the run; the energy and minimum clearance of the accepted steps.
    """
    n, m = model.n, model.m
    h = model.time_step
    record = states.shape[0] > 0
    hold = torques.shape[0] == 1
    energy = 0.0
    min_clear = NO_OBSTACLE
    done = 0
    status = RUNNING
    for j in range(n_steps):
        k = step + j
        row = 0 if hold else j
        draw_step_noise(model, ws, k, n, m)
        for idx in range(m):
            if model.sample_hold:
                u = respond(model, ws, k, idx, torques[row, idx])
            else:
                u = saturate(torques[row, idx], model.torque_limit[idx])
            ws.motor[idx] = u + ws.noise[2 * n + idx]
        plant_rk4_step(model, ws, x, k * h, n, m)
        t_next = (k + 1) * h
        cost, runaway = step_cost(model, ws, t_next, ws.next_state, n)
        if runaway:
            status = DIVERGED
            break
        for i in range(2 * n):
            x[i] = ws.next_state[i]
        energy += cost
        done += 1
        clear = clearance_at(model, ws, t_next, x)
        min_clear = min(min_clear, clear)
        if record:
            for i in range(2 * n):
                states[k + 1, i] = x[i]
            clearances[k + 1] = clear
        if clear <= 0.0:
            status = COLLISION
            break
    return status, energy, done, min_clear
