"""An optimal-control reference for the physical arm: :func:`solve_torques` (docs/trajopt.md).

Every other solver of the package chooses PSCs; this one chooses the motor torques
themselves, so it bounds from below (locally) what any switching plan can achieve on the
physical plant. It minimises eq. (21),

    E = sum over the N integration steps of e_k^T W e_k,   e_k = x_k - x_d(t_k),

by direct multiple shooting with CasADi and IPOPT:

* the horizon is cut into K torque intervals (``intervals``, 200 by default: 0.05 s on the
  paper scenario), one torque per motor held over each; the decision variables are those
  K m torques and the states at the K + 1 interval boundaries, the first fixed at the
  start state;
* inside an interval the arm moves by the engine's own discretisation, written anew in
  CasADi's symbols from the scenario's :class:`~ua_env.scenarios.parts.Arm`: N / K classic
  RK4 steps of the scenario's time step, the torques held over every stage, the planar
  n-link dynamics M(q) q'' + h(q, q') = B u of docs/physics.md (motors on the actuated
  joints, nothing on a passive one, no virtual force); each interval's end must meet the
  next boundary state (the shooting gaps, equality constraints);
* each torque lies within the scenario's ``[limits] torque``;
* at every boundary state, ``points_per_link`` points evenly along each link keep a
  clearance of at least ``margin`` from every circle obstacle (as squared distances, which
  are smooth); other obstacle shapes and moving obstacles are refused with a one-line
  error;
* the final angles lie within ``goal_margin`` of the goal (half the scenario's goal
  tolerance by default), so that the result reaches the goal.

IPOPT starts from a warm start, the motion of a PSC plan on the physical plant: its states
at the boundaries and the mean over each interval of the torques its motors applied
(:func:`~ua_env.rollouts.torques.applied_torques`). The
answer is judged only by replaying it in the project's own engine,
:func:`ua_env.rollouts.torques.simulate_torques` (collisions are checked there against the
exact link segments after every step, not only at sampled points and boundaries).

``python -m optimizers.trajopt`` runs the reference problem of docs/trajopt.md and prints
its numbers. Needs the ``trajopt`` extra (``casadi``).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from dataclasses import dataclass

import numpy as np

from ua_env.io.checks import check_number
from ua_env.physics.controllers import desired_motion_into
from ua_env.physics.model import model_for
from ua_env.rollouts.simulate import SimulationResult, simulate
from ua_env.rollouts.torques import applied_torques, simulate_torques
from ua_env.scenarios.parts import Circle
from ua_env.scenarios.scenario import Scenario

__all__ = [
    "REFERENCE_PLAN",
    "TrajoptResult",
    "coupling_matrix",
    "interval_function",
    "main",
    "plan_limited_scenario",
    "solve_torques",
]

#: The robust PSC plan of docs/robustness.md (``receding``, 5 mm margin on 16 plants): the
#: reference problem's warm start.
REFERENCE_PLAN = "22221202211112112112"


@dataclass(frozen=True)
class TrajoptResult:
    """What :func:`solve_torques` found.

    Attributes:
        torques: the motor torques of every integration step, (N, m) [N m] (each interval's
            torque repeated over its steps), ready for ``simulate_torques``.
        interval_torques: one torque per motor and interval, (K, m) [N m].
        replay: the torques replayed by :func:`~ua_env.rollouts.torques.simulate_torques`:
            the result that counts.
        warm_start: the motion IPOPT started from (the PSC plan's on the physical plant).
        objective: eq. (21) as IPOPT's model computes it at its answer.
        status: IPOPT's return status (``"Solve_Succeeded"``,
            ``"Maximum_Iterations_Exceeded"`` ...).
        iterations: IPOPT's iterations.
        seconds: wall time of the solve (building the problem included).
    """

    torques: np.ndarray
    interval_torques: np.ndarray
    replay: SimulationResult
    warm_start: SimulationResult
    objective: float
    status: str
    iterations: int
    seconds: float


def coupling_matrix(arm) -> np.ndarray:
    """The constant matrix A_jk = sum over i >= max(j, k) of m_i L_ij L_ik [kg m^2] of
    docs/physics.md, L_ij = l_j (j < i), r_i (j = i), 0 (j > i)."""
    n = arm.n_joints
    lever = np.zeros((n, n))
    for i in range(n):
        lever[i, :i] = arm.lengths[:i]
        lever[i, i] = arm.com[i]
    return np.einsum("i,ij,ik->jk", np.asarray(arm.masses), lever, lever)


def _casadi():
    try:
        import casadi
    except ImportError:
        raise ImportError(
            "solve_torques needs CasADi: pip install 'ua-env[trajopt]'"
        ) from None
    return casadi


def _arm_acceleration(ca, arm, x, u):
    """q'' of the planar arm at the state x (2n) under motor torques u (m), symbolic."""
    n = arm.n_joints
    q, qd = x[:n], x[n:]
    coupling = coupling_matrix(arm)
    theta = ca.cumsum(q)
    omega = ca.cumsum(qd)
    lower = np.tril(np.ones((n, n)))  # theta = T q
    d = ca.SX(n, n)
    s = ca.SX(n, n)
    for j in range(n):
        for k in range(n):
            inertia = arm.inertias[j] if j == k else 0.0
            d[j, k] = coupling[j, k] * ca.cos(theta[j] - theta[k]) + inertia
            s[j, k] = coupling[j, k] * ca.sin(theta[j] - theta[k])
    mass = ca.mtimes([ca.DM(lower.T), d, ca.DM(lower)])
    bias = ca.mtimes(ca.DM(lower.T), ca.mtimes(s, omega**2))
    force = ca.SX(n, 1)
    for idx, joint in enumerate(arm.active):
        force[joint] = u[idx]
    return ca.solve(mass, force - bias)


def interval_function(ca, scenario: Scenario, substeps: int):
    """The CasADi function (x0, u, x_desired (2n, substeps)) -> (x_end, cost) of one torque
    interval: ``substeps`` classic RK4 steps of the scenario's time step from x0 under the
    motor torques u held over every stage, and eq. (21)'s cost of the states they reach
    against the desired states. ``ca`` is the casadi module."""
    arm = scenario.arm
    n, m = arm.n_joints, len(arm.active)
    h = scenario.time_step
    weights = np.asarray(scenario.weights)
    x = ca.SX.sym("x", 2 * n)
    u = ca.SX.sym("u", m)
    f = ca.Function("f", [x, u], [ca.vertcat(x[n:], _arm_acceleration(ca, arm, x, u))])
    x0 = ca.SX.sym("x0", 2 * n)
    target = ca.SX.sym("x_desired", 2 * n, substeps)
    state, cost = x0, 0
    for j in range(substeps):
        k1 = f(state, u)
        k2 = f(state + 0.5 * h * k1, u)
        k3 = f(state + 0.5 * h * k2, u)
        k4 = f(state + h * k3, u)
        state = state + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        error = state - target[:, j]
        cost = cost + ca.dot(weights * error, error)
    return ca.Function("interval", [x0, u, target], [state, cost])


def _link_points(ca, arm, q, points_per_link: int):
    """(2, n points_per_link) positions of points evenly along each link at angles q."""
    theta = ca.cumsum(q)
    joint = ca.DM.zeros(2, 1)
    columns = []
    for i in range(arm.n_joints):
        tip = joint + arm.lengths[i] * ca.vertcat(ca.cos(theta[i]), ca.sin(theta[i]))
        for f in np.linspace(0.0, 1.0, points_per_link):
            columns.append((1 - f) * joint + f * tip)
        joint = tip
    return ca.horzcat(*columns)


def _circles(scenario: Scenario) -> list[Circle]:
    for i, obstacle in enumerate(scenario.obstacles):
        if not isinstance(obstacle, Circle):
            raise ValueError(
                f"solve_torques handles circle obstacles only: obstacle {i} is a "
                f"{type(obstacle).__name__}"
            )
        if obstacle.motion.kind != "static":
            raise ValueError(
                f"solve_torques handles static obstacles only: obstacle {i} moves "
                f"({obstacle.motion.kind})"
            )
    return list(scenario.obstacles)


def _warm_start(scenario: Scenario, warm_start) -> tuple[SimulationResult, np.ndarray]:
    """The warm start's motion on the physical plant and its torques (N, m): a PSC sequence
    simulated (the torques it applied), or torques replayed."""
    array = np.asarray(warm_start)
    if array.ndim == 2:
        return simulate_torques(scenario, array), array
    if isinstance(warm_start, str):
        warm_start = [int(c) for c in warm_start]
    motion = simulate(scenario, warm_start)
    return motion, applied_torques(motion)


def solve_torques(
    scenario: Scenario | str,
    warm_start,
    *,
    intervals: int = 200,
    margin: float = 0.01,
    points_per_link: int = 11,
    goal_margin: float | None = None,
    max_iter: int = 400,
    verbose: bool = False,
) -> TrajoptResult:
    """Minimise eq. (21) over the motor torques of ``scenario``'s physical arm.

    Args:
        scenario: a scenario with ``plant = "physical"`` (a name or path is loaded), circle
            obstacles only, static; its ``[limits] torque`` bound the torques (none: free).
        warm_start: where IPOPT starts: a PSC sequence (K indices, or a string of digits
            such as :data:`REFERENCE_PLAN`), played on the scenario by ``simulate``, or an
            (N, m) torque array, replayed by ``simulate_torques``. The motion must not
            fail early: its states are the boundary states' first guess.
        intervals: K, the torque intervals; must divide the scenario's N integration steps.
        margin: the least clearance [m] of every sampled link point from every circle, at
            every interval boundary.
        points_per_link: points sampled evenly along each link, both ends included (>= 2).
        goal_margin: the largest final angle error [rad] allowed; default half the
            scenario's goal tolerance.
        max_iter: IPOPT's iteration limit.
        verbose: print IPOPT's log.

    Returns a :class:`TrajoptResult`; its ``replay`` is what the engine makes of the answer.
    """
    started = time.perf_counter()
    ca = _casadi()
    scenario, model = model_for(scenario)
    if not scenario.plant_spec.is_physical:
        raise ValueError("solve_torques needs a scenario with plant = 'physical' (motors only)")
    circles = _circles(scenario)
    n_steps = model.n_steps
    if not isinstance(intervals, int) or intervals < 1 or n_steps % intervals:
        raise ValueError(
            f"intervals must be a positive divisor of the scenario's {n_steps} steps, "
            f"got {intervals!r}"
        )
    if not isinstance(points_per_link, int) or points_per_link < 2:
        raise ValueError(f"points_per_link must be an integer >= 2, got {points_per_link!r}")
    margin = check_number("margin", margin, minimum=0)
    goal_margin = 0.5 * scenario.goal_tolerance if goal_margin is None else float(goal_margin)
    warm, warm_torques = _warm_start(scenario, warm_start)
    if warm.steps < n_steps:
        raise ValueError(
            f"the warm start fails ({warm.outcome.label} after {warm.steps} of {n_steps} "
            "steps): start from a motion that runs the whole horizon"
        )

    arm = scenario.arm
    n, m = arm.n_joints, model.m
    substeps = n_steps // intervals
    desired = np.zeros((n_steps + 1, 2 * n))
    for k in range(n_steps + 1):
        desired_motion_into(model, k * model.time_step, desired[k, :n], desired[k, n:],
                            np.zeros(n))  # fmt: skip
    targets = desired[1:].reshape(intervals, substeps, 2 * n).transpose(0, 2, 1)
    step = interval_function(ca, scenario, substeps).map(intervals)
    # IPOPT works best on an objective of order one.
    scale = 1.0 / max(warm.energy, 1.0)

    opti = ca.Opti()
    states = opti.variable(2 * n, intervals + 1)
    torques = opti.variable(m, intervals)
    ends, costs = step(states[:, :-1], torques, ca.DM(np.hstack(list(targets))))
    opti.minimize(scale * ca.sum2(costs))
    opti.subject_to(states[:, 0] == model.start)
    opti.subject_to(states[:, 1:] == ends)
    limits = model.torque_limit
    for a in range(m):
        if math.isfinite(limits[a]):
            opti.subject_to(opti.bounded(-limits[a], torques[a, :], limits[a]))
    for k in range(1, intervals + 1):
        points = _link_points(ca, arm, states[:n, k], points_per_link)
        for circle in circles:
            offset = points - ca.DM(circle.center)
            reach = circle.radius + margin
            opti.subject_to(ca.sum1(offset**2) >= reach**2)
    goal = model.goal[:n]
    opti.subject_to(opti.bounded(goal - goal_margin, states[:n, -1], goal + goal_margin))

    opti.set_initial(states, warm.states[::substeps].T)
    mean_torques = warm_torques.reshape(intervals, substeps, m).mean(axis=1)
    opti.set_initial(torques, np.clip(mean_torques, -limits, limits).T)
    opti.solver("ipopt", {"print_time": False},
                {"max_iter": int(max_iter), "print_level": 5 if verbose else 0,
                 "sb": "yes"})  # fmt: skip
    try:
        solution = opti.solve()
        values = solution.value
        stats = solution.stats()
    except RuntimeError:  # not converged: the last iterate is still an answer to judge
        values = opti.debug.value
        stats = opti.stats()
    interval_torques = np.atleast_2d(np.asarray(values(torques), dtype=np.float64))
    interval_torques = interval_torques.reshape(m, intervals).T
    # IPOPT may step past a bound by its tolerance; the motors cannot.
    interval_torques = np.clip(interval_torques, -limits, limits)
    step_torques = np.repeat(interval_torques, substeps, axis=0)
    return TrajoptResult(
        torques=step_torques,
        interval_torques=interval_torques,
        replay=simulate_torques(scenario, step_torques),
        warm_start=warm,
        objective=float(values(ca.sum2(costs))),
        status=str(stats.get("return_status", "unknown")),
        iterations=int(stats.get("iter_count", -1)),
        seconds=time.perf_counter() - started,
    )


def plan_limited_scenario(scenario: Scenario | str, plan) -> tuple[Scenario, SimulationResult]:
    """``scenario`` on the physical plant with each motor limited to the largest torque
    that ``plan`` (a PSC sequence) makes it deliver there, and that plan's motion on the
    unlimited physical plant."""
    scenario, _ = model_for(scenario)
    unlimited = dataclasses.replace(scenario.limits, torque=())
    physical = dataclasses.replace(scenario, plant="physical", limits=unlimited)
    sequence = [int(c) for c in plan] if isinstance(plan, str) else plan
    reference = simulate(physical, sequence)
    largest = tuple(float(t) for t in np.abs(reference.torques).max(axis=0))
    limited = dataclasses.replace(physical, limits=dataclasses.replace(physical.limits,
                                                                       torque=largest))
    return limited, reference


def main(argv: list[str] | None = None) -> int:
    """``python -m optimizers.trajopt``: the reference problem of docs/trajopt.md."""
    parser = argparse.ArgumentParser(
        prog="python -m optimizers.trajopt",
        description="Torque trajectory optimisation (CasADi + IPOPT) on the physical arm, "
        "warm-started from a PSC plan, replayed in ua-env's engine.",
    )
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--plan", default=REFERENCE_PLAN, help="the PSC plan to start from")
    parser.add_argument("--intervals", type=int, default=200)
    parser.add_argument("--margin", type=float, default=0.01, help="clearance margin [m]")
    parser.add_argument("--points-per-link", type=int, default=11)
    parser.add_argument("--max-iter", type=int, default=400)
    parser.add_argument("--verbose", action="store_true", help="print IPOPT's log")
    args = parser.parse_args(argv)
    try:
        scenario, reference = plan_limited_scenario(args.scenario, args.plan)
        result = solve_torques(
            scenario, args.plan, intervals=args.intervals, margin=args.margin,
            points_per_link=args.points_per_link, max_iter=args.max_iter, verbose=args.verbose,
        )  # fmt: skip
    except (ValueError, ImportError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    replay = result.replay
    limits = ", ".join(f"{t:.4g}" for t in scenario.limits.torque)
    rows = [
        ("scenario", f"{scenario.name}, physical plant, torque limits ({limits}) N m"),
        ("PSC plan", f"{args.plan}: {reference.outcome.label}, E = {reference.energy:.4g}, "
                     f"final error {reference.max_angle_error:.4f} rad, clearance "
                     f"{reference.min_clearance * 1e3:.1f} mm"),
        ("trajopt", f"{replay.outcome.label}, goal {'reached' if replay.reached_goal else 'missed'}"
                    f", E = {replay.energy:.4g} ({replay.energy / reference.energy:.3f}x the "
                    f"plan), final error {replay.max_angle_error:.4f} rad, clearance "
                    f"{replay.min_clearance * 1e3:.1f} mm"),
        ("IPOPT", f"{result.status} after {result.iterations} iterations, {result.seconds:.0f} s"
                  f", its E = {result.objective:.4g}"),
    ]  # fmt: skip
    for label, text in rows:
        print(f"{label:<10}{text}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
