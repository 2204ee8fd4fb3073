"""Play one whole switching sequence: :func:`simulate` and its :class:`SimulationResult`.

``simulate`` runs exactly the code the env runs (:func:`ua_env.physics.integrator.advance`, one
switching interval after another), so stepping the env with the same actions gives the same
numbers to the last bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ua_env.io.checks import check_bool
from ua_env.io.pscs import check_pscs
from ua_env.physics.integrator import reported_clearance, rollout
from ua_env.physics.model import make_workspace, model_for
from ua_env.physics.outcome import (
    Outcome,
    final_errors,
    goal_error,
    penalised_score,
    reaches_goal,
)
from ua_env.scenarios.scenario import Scenario

__all__ = ["SimulationResult", "simulate", "validate_sequence"]


def validate_sequence(
    sequence, n_intervals: int, n_controllers: int, *, name: str = "sequence"
) -> np.ndarray:
    """Check one PSC sequence (K integer indices) and return it as int64; see
    :mod:`ua_env.io.pscs` for the contract (integers only, the first bad position named;
    ``name`` is the argument's name in the messages)."""
    return check_pscs(
        sequence,
        n_controllers,
        name=name,
        shape=(n_intervals,),
        meaning=": one PSC index per switching interval",
    )


@dataclass(frozen=True)
class SimulationResult:
    """What one rollout did. Arrays cover the steps that ran (``steps`` of them).

    Attributes:
        scenario: the :class:`~ua_env.scenarios.scenario.Scenario` that was played.
        sequence: the PSC index of each switching interval, shape (K,); empty for a
            torque replay (:func:`ua_env.simulate_torques`).
        virtual_force: whether the VSDM force was on (off = the paper's CTM comparison).
        outcome: how the rollout ended, an :class:`~ua_env.physics.outcome.Outcome`.
        energy: eq. (21) summed over the steps that ran.
        score: the penalised score (:mod:`ua_env.physics.outcome`); equals ``energy`` if completed.
        steps: number of RK4 steps that ran (N if completed).
        min_clearance: smallest link-obstacle signed distance seen [m] (inf: no obstacles).
        times: shape (steps + 1,) [s].
        states: shape (steps + 1, 2n), row 0 is the start.
        clearances: shape (steps + 1,) [m].
        torques: actuated torques at the start of each step, shape (steps, m) [N m]; for a
            torque replay the torques given.
        controllers: the PSC active during each step, shape (steps,); -1 for a torque
            replay.
    """

    scenario: Scenario
    sequence: np.ndarray
    virtual_force: bool
    outcome: Outcome
    energy: float
    score: float
    steps: int
    min_clearance: float
    times: np.ndarray
    states: np.ndarray
    clearances: np.ndarray
    torques: np.ndarray
    controllers: np.ndarray

    @property
    def final_state(self) -> np.ndarray:
        """The last accepted state (never NaN), shape (2n,)."""
        return self.states[-1]

    @property
    def final_angles(self) -> np.ndarray:
        return self.states[-1, : self.scenario.n_joints]

    @property
    def max_angle_error(self) -> float:
        """max_i |q_i - q_d,i| at the end [rad] (the paper reports 0.042 rad)."""
        return float(final_errors(self.states[-1], self.scenario.goal, self.scenario.n_joints))

    @property
    def completed(self) -> bool:
        """Whether the rollout ran the whole horizon without a failure (goal or not)."""
        return self.outcome is Outcome.COMPLETED

    @property
    def reached_goal(self) -> bool:
        """Whether the rollout *succeeded*: it completed and ends within the scenario's
        ``goal_tolerance`` of the goal (:attr:`max_angle_error`; docs/outcomes.md)."""
        return bool(reaches_goal(self.outcome, self.max_angle_error, self.scenario.goal_tolerance))

    def running_energy(self) -> np.ndarray:
        """The energy E of eq. (21) spent up to each recorded state, shape (steps + 1,):
        0 at the start, :attr:`energy` (to rounding) at the end. For animations.

        The step cost is the engine's (``ua_env/physics/integrator.py``, ``advance``):
        e^T W e with e = x_k - x_d(t_k), the desired motion from the same compiled
        ``desired_motion_into``, summed in the same order.
        """
        from ua_env.physics.controllers import desired_motion_into

        _, model = model_for(self.scenario)
        n, h, w = model.n, model.time_step, model.weights
        q_des, qd_des, qdd_des = np.zeros(n), np.zeros(n), np.zeros(n)
        energy = np.zeros(self.steps + 1)
        total = 0.0
        for k in range(1, self.steps + 1):
            desired_motion_into(model, k * h, q_des, qd_des, qdd_des)
            x = self.states[k]
            cost = 0.0
            for i in range(n):
                eq = float(x[i] - q_des[i])
                ev = float(x[n + i] - qd_des[i])
                cost += float(w[i]) * eq * eq + float(w[n + i]) * ev * ev
            total += cost
            energy[k] = total
        return energy

    def summary(self) -> str:
        """A few human-readable lines."""
        angles = ", ".join(f"{a:.4f}" for a in self.final_angles)
        if self.sequence.size == 0:  # simulate_torques: no PSC ran
            how, plan = "motor torques, physical plant", "none (motor torques given)"
        else:
            how = "VSDM" if self.virtual_force else "no virtual force (CTM)"
            plan = " ".join(str(int(c)) for c in self.sequence)
        return "\n".join(
            [
                f"scenario        {self.scenario.name} ({how})",
                f"sequence        {plan}",
                f"outcome         {self.outcome.label} after "
                f"{self.steps * self.scenario.time_step:g} s ({self.steps} steps)",
                f"energy E        {self.energy:.6g}",
                f"score           {self.score:.6g}",
                f"final angles    ({angles}) rad, max |q - q_d| = {self.max_angle_error:.4f} rad",
                f"goal            {'reached' if self.reached_goal else 'missed'} "
                f"(tolerance {self.scenario.goal_tolerance:g} rad)",
                f"min clearance   {self.min_clearance:.4f} m",
            ]
        )

    def to_dict(self) -> dict:
        """JSON-ready summary (no trajectories)."""
        clearance = self.min_clearance
        return {
            "scenario": self.scenario.name,
            "sequence": [int(c) for c in self.sequence],
            "virtual_force": self.virtual_force,
            "outcome": self.outcome.label,
            "energy": self.energy,
            "score": self.score,
            "steps": self.steps,
            "final_state": [float(v) for v in self.final_state],
            "max_angle_error": self.max_angle_error,
            "reached_goal": self.reached_goal,
            "min_clearance": clearance if math.isfinite(clearance) else None,
        }


def simulate(
    scenario: Scenario | str | Path, sequence, *, virtual_force: bool = True
) -> SimulationResult:
    """Play the PSC ``sequence`` (one index per switching interval) on ``scenario``.

    Args:
        scenario: a :class:`~ua_env.scenarios.scenario.Scenario`, a built-in name or a TOML path.
        sequence: K integer PSC indices (K = ``scenario.n_intervals``).
        virtual_force: ``False`` switches the VSDM force off (the paper's CTM comparison);
            collisions still end the rollout. A bool: anything else is a ``TypeError``.

    >>> result = simulate("paper", [2] * 20)
    >>> result.outcome.label, result.steps
    ('completed', 1000)
    """
    check_bool("virtual_force", virtual_force)
    scenario, model = model_for(scenario)
    seq = validate_sequence(sequence, model.n_intervals, model.psc_controlled.shape[0])
    ws = make_workspace(model)
    n_steps, n2 = model.n_steps, 2 * model.n
    states = np.zeros((n_steps + 1, n2))
    clearances = np.zeros(n_steps + 1)
    torques = np.zeros((n_steps, model.m))
    x = np.zeros(n2)
    status, energy, steps, min_clear = rollout(
        model, ws, seq, bool(virtual_force), x, states, clearances, torques
    )
    outcome = Outcome(status)
    final_error = goal_error(states[steps], model.goal, model.n)
    score = penalised_score(energy, status, steps, model.n_steps, model.step_cost_bound,
                            final_error, model.goal_tolerance)  # fmt: skip
    controllers = np.repeat(seq, model.steps_per_interval)[:steps]
    return SimulationResult(
        scenario=scenario,
        sequence=seq,
        virtual_force=bool(virtual_force),
        outcome=outcome,
        energy=float(energy),
        score=float(score),
        steps=int(steps),
        min_clearance=float(reported_clearance(min_clear)),
        times=np.arange(steps + 1) * model.time_step,
        states=states[: steps + 1],
        clearances=clearances[: steps + 1],
        torques=torques[:steps],
        controllers=controllers,
    )
