"""Every solver of ua-env behind one interface: :class:`~optimizers.solvers.base.Solver`
and :class:`~optimizers.solvers.base.Problem` (:mod:`~optimizers.solvers.base`), the
name-to-solver registry (:mod:`~optimizers.solvers.registry`, which imports a built-in
solver's module on first use) and the solvers themselves: ``ga``
(:mod:`~optimizers.solvers.ga`, its checkpoints in :mod:`~optimizers.solvers.ga_checkpoint`),
``random`` and ``constant`` (:mod:`~optimizers.solvers.baselines`), ``receding``
(:mod:`~optimizers.solvers.receding`), ``mpc`` (:mod:`optimizers.solvers.mpc`), ``ppo``
(:mod:`optimizers.solvers.ppo`) and OMPL's planners (:mod:`~optimizers.solvers.ompl_planners`).
The robust objective every solver can optimise is :mod:`~optimizers.solvers.robust`, with the
paper plant's draws in :mod:`~optimizers.solvers.paper_draws`.

A solver may import ua_env, :mod:`optimizers.common` and other solvers' modules; never the
benchmark or the commands (docs/architecture.md).
"""

from optimizers.solvers.base import Problem, Solver, SolveResult
from optimizers.solvers.registry import available_solvers, get_solver, register_solver

__all__ = [
    "Problem",
    "SolveResult",
    "Solver",
    "available_solvers",
    "get_solver",
    "register_solver",
]
