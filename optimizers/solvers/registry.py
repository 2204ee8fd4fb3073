"""Solvers by name: the built-ins and any a third-party package registers.

Built-in solvers register themselves with :func:`register_solver` when their module is
imported. Other packages add theirs through the entry-point group ``ua_env.solvers``::

    # in the other package's pyproject.toml
    [project.entry-points."ua_env.solvers"]
    my-solver = "my_package.solver:MySolver"

:func:`available_solvers` and :func:`get_solver` load that group on first use; a built-in
solver's module is imported only when that solver is asked for.
"""

from __future__ import annotations

import inspect
from importlib import import_module
from importlib.metadata import entry_points
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from optimizers.solvers.base import Solver

__all__ = [
    "ENTRY_POINT_GROUP",
    "available_solvers",
    "get_solver",
    "register_solver",
    "solver_class",
    "takes_setting",
]

ENTRY_POINT_GROUP = "ua_env.solvers"

# Where each built-in solver lives; importing the module registers it. Imported only when
# the solver is asked for, so that the baselines work without the GA's DEAP installed.
_BUILTINS = {
    "ga": "optimizers.solvers.ga",
    "random": "optimizers.solvers.baselines",
    "constant": "optimizers.solvers.baselines",
    "receding": "optimizers.solvers.receding",
    "mpc": "optimizers.solvers.mpc.nominal_solver",
    "ppo": "optimizers.solvers.ppo",
    "ompl-rrt": "optimizers.solvers.ompl_planners",
    "ompl-kpiece": "optimizers.solvers.ompl_planners",
    "ompl-est": "optimizers.solvers.ompl_planners",
    "annealing": "optimizers.solvers.annealing",
    "mcts": "optimizers.solvers.mcts",
    "optuna-tpe": "optimizers.solvers.optuna_tpe",
    "nevergrad": "optimizers.solvers.nevergrad_opt",
}
_SOLVERS: dict[str, type[Solver]] = {}
_loaded = False


def register_solver(cls: type[Solver]) -> type[Solver]:
    """Class decorator: make ``cls`` available under ``cls.name``."""
    name = getattr(cls, "name", "")
    if not name:
        raise ValueError(f"solver class {cls.__name__} must set a non-empty `name`")
    existing = _SOLVERS.get(name)
    if existing is not None and existing is not cls:
        raise ValueError(
            f"solver name {name!r} is taken by {existing.__module__}.{existing.__name__}"
        )
    _SOLVERS[name] = cls
    return cls


def _load_entry_points() -> None:
    """Register the third-party solvers of the entry-point group, once per process."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    for entry in entry_points(group=ENTRY_POINT_GROUP):
        cls = entry.load()
        if getattr(cls, "name", "") != entry.name:
            raise ValueError(
                f"entry point {entry.name!r} in group {ENTRY_POINT_GROUP!r} loads a solver "
                f"named {getattr(cls, 'name', '')!r}; the two must agree"
            )
        register_solver(cls)


def available_solvers() -> list[str]:
    """Names of every registered solver (built-in and third-party), sorted."""
    _load_entry_points()
    return sorted(set(_BUILTINS) | set(_SOLVERS))


def solver_class(name: str) -> type[Solver]:
    """The class of the solver called ``name`` (its module imported on first use)."""
    _load_entry_points()
    if name not in _SOLVERS and name in _BUILTINS:
        import_module(_BUILTINS[name])
    try:
        return _SOLVERS[name]
    except KeyError:
        raise KeyError(
            f"unknown solver {name!r}; available: {', '.join(available_solvers())}"
        ) from None


def get_solver(name: str, **settings: Any) -> Solver:
    """An instance of the solver called ``name``, built with ``settings``."""
    return solver_class(name)(**settings)


def takes_setting(name: str, setting: str) -> bool:
    """Whether the solver called ``name`` has the constructor argument ``setting`` (False
    if its module cannot be imported, e.g. an optional dependency is missing)."""
    try:
        cls = solver_class(name)
    except ImportError:
        return False
    return setting in inspect.signature(cls).parameters
