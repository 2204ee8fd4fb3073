"""Solvers by name: the built-ins and any a third-party package registers.

Built-in solvers register themselves with :func:`register_solver` when their module is
imported. Other packages add theirs through the entry-point group ``ua_env.solvers``::

    # in the other package's pyproject.toml
    [project.entry-points."ua_env.solvers"]
    my-solver = "my_package.solver:MySolver"

:func:`available_solvers` and :func:`get_solver` load that group on first use.
"""

from __future__ import annotations

from importlib import import_module
from importlib.metadata import entry_points
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from optimizers.base import Solver

__all__ = ["ENTRY_POINT_GROUP", "available_solvers", "get_solver", "register_solver"]

ENTRY_POINT_GROUP = "ua_env.solvers"

# Modules holding the built-in solvers; importing one registers its solver.
_BUILTIN_MODULES = ("optimizers.ga", "optimizers.baselines", "optimizers.receding")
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


def _load_all() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    for module in _BUILTIN_MODULES:
        import_module(module)
    for entry in entry_points(group=ENTRY_POINT_GROUP):
        cls = entry.load()
        if getattr(cls, "name", "") != entry.name:
            raise ValueError(
                f"entry point {entry.name!r} in group {ENTRY_POINT_GROUP!r} loads a solver "
                f"named {getattr(cls, 'name', '')!r}; the two must agree"
            )
        register_solver(cls)


def available_solvers() -> list[str]:
    """Names of every registered solver, sorted."""
    _load_all()
    return sorted(_SOLVERS)


def get_solver(name: str, **settings: Any) -> Solver:
    """An instance of the solver called ``name``, built with ``settings``."""
    _load_all()
    try:
        cls = _SOLVERS[name]
    except KeyError:
        raise KeyError(
            f"unknown solver {name!r}; available: {', '.join(available_solvers())}"
        ) from None
    return cls(**settings)
