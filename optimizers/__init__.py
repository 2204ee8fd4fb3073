"""Solvers for ua-env scenarios, behind one interface (:class:`optimizers.base.Solver`).

>>> from optimizers import get_solver
>>> result = get_solver("ga", population=20, generations=5).solve("paper", seed=0)  # doctest: +SKIP

Built-ins: ``ga`` (the paper's DEAP genetic algorithm), ``random`` (random search) and
``constant`` (the best single PSC held throughout). Third-party solvers join through the
``ua_env.solvers`` entry-point group (see :mod:`optimizers.registry`).
"""

from optimizers.base import Problem, Solver, SolveResult
from optimizers.registry import available_solvers, get_solver, register_solver

__all__ = [
    "Problem",
    "SolveResult",
    "Solver",
    "available_solvers",
    "get_solver",
    "register_solver",
]
