"""The solver ``mpc``: MPC's closed loop (:class:`~optimizers.solvers.mpc.solver.MPCPolicy`)
run on the nominal scenario, its applied sequence the result (docs/robustness.md, "Closed
loop: mpc")."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from optimizers.solvers.base import Problem, Solver
from optimizers.solvers.mpc.settings import MPCSettings
from optimizers.solvers.mpc.solver import MPCPolicy
from optimizers.solvers.registry import register_solver
from ua_env.rollouts.batch import advance_states
from ua_env.scenarios.scenario import load_scenario

__all__ = ["MPC"]


@register_solver
class MPC(Solver):
    """Closed-loop receding-horizon control on the nominal scenario, as a solver.

    The first plan is made with what the budget leaves after the closed loop (at most
    ``first_budget``); the closed loop replans at each of the K intervals with
    ``replan_budget`` candidates (fewer if the budget is small: every candidate rollout is
    one evaluation). The result is the better of the first plan and the closed-loop
    sequence, both evaluated; on the nominal model with ``margin = 0`` the closed loop is
    never worse. Arguments as for :class:`MPCPolicy`.
    """

    name = "mpc"
    #: the fields of MPCSettings added after rows were written, each at its old behaviour
    ADDED_SETTINGS: ClassVar[dict[str, Any]] = {"settings": {
        "goal_band": 0.0, "verify_delay": 0.0, "identify_delay": 0.0, "rescue_budget": 0,
        "lost_rescue": False}}

    def __init__(self, settings: MPCSettings | None = None, **fields):
        self.settings = MPCSettings.merged(settings, **fields)

    def default_budget(self, scenario) -> int:
        k = load_scenario(scenario).n_intervals
        return self.settings.first_budget + k * self.settings.replan_budget + 2

    def _search(self, problem: Problem) -> dict[str, Any]:
        k, p, budget = problem.n_intervals, problem.n_controllers, problem.budget
        replan = self.settings.replan_budget
        # Two evaluations are kept for the first plan and the closed-loop sequence.
        first = min(self.settings.first_budget, budget - 2 - k * replan)
        if first <= p:  # the first plan needs P constants and one more candidate
            replan = (budget - 3 - p) // k
            first = budget - 2 - k * replan
        if replan < p:
            raise ValueError(
                f"a budget of {budget} evaluations cannot pay for mpc's closed loop: it needs "
                f"at least {3 + p + k * p} (P candidates per replanning, K = {k})"
            )
        policy = MPCPolicy(
            self.settings,
            replan_budget=replan,
            first_budget=first,
            seed=int(problem.rng.integers(2**62)),
            virtual_force=problem.virtual_force,
        )
        policy.reset(problem.scenario)
        problem.charge(policy.evaluations)
        (first_score,) = problem.evaluate(policy.first_plan[None, :])
        state = np.asarray(problem.scenario.start, dtype=np.float64)
        memory = None  # the digital controller's (none without a delay or a response)
        for j in range(k):
            spent = policy.evaluations
            psc = policy(state, j)
            problem.charge(policy.evaluations - spent)
            step = advance_states(problem.scenario, state[None, :], j, psc,
                                  virtual_force=problem.virtual_force, memory=memory)
            if not step.completed[0]:  # the closed loop failed: the rest stays as planned
                break
            state, memory = step.state[0], step.memory
        (closed_score,) = problem.evaluate(policy.plan[None, :])
        # No wall times here: the extras are a pure function of the seed.
        return {
            "first_plan": policy.first_plan.tolist(),
            "first_plan_score": float(first_score),
            "closed_loop_sequence": policy.plan.tolist(),
            "closed_loop_score": float(closed_score),
            "replan_budget": replan,
            "first_budget": first,
        }
