"""Solvers for ua-env scenarios and the benchmark that compares them.

>>> from optimizers import get_solver
>>> result = get_solver("ga", population=20, generations=5).solve("paper", seed=0)  # doctest: +SKIP

The package has four rooms (docs/architecture.md): :mod:`optimizers.solvers` (the interface,
the registry and every solver: ``ga``, ``random``, ``constant``, ``receding``, ``mpc``,
``ppo`` and OMPL's planners; third-party solvers join through the ``ua_env.solvers``
entry-point group, :mod:`optimizers.solvers.registry`), :mod:`optimizers.benchmark` (suites,
certified optima, statistics and the leaderboard), :mod:`optimizers.cli` (the ``ua-*``
commands) and :mod:`optimizers.common` (what the three share).

**Moved modules.** Until 2026-12 the modules lay side by side in this folder. Their old
import paths (``optimizers.ga``, ``optimizers.ppo.envs``, ``optimizers.leaderboard``,
``python -m optimizers.ppo.selection`` ...) still work, *deprecated*: :data:`MOVED` maps each
to its new place, and importing an old path gives the module at the new one (the same
object, so classes and registries are shared) with a :class:`DeprecationWarning`. A
package's submodules follow it (``optimizers.ppo.<x>`` is ``optimizers.solvers.ppo.<x>``).

**Short paths.** :data:`SHORT_PATHS` gives a few modules a second, current path without a
warning: ``optimizers.trajopt`` is :mod:`optimizers.solvers.trajopt`.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import types
import warnings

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

#: Deprecated import path -> the module's place now, or the places whose names the old module
#: offered (the first a package, whose submodules it has). A path not listed whose parent
#: package is (``optimizers.ppo.envs``) moves with it.
MOVED: dict[str, str | tuple[str, ...]] = {
    "optimizers.anytime": "optimizers.benchmark.anytime",
    "optimizers.base": "optimizers.solvers.base",
    "optimizers.baselines": "optimizers.solvers.baselines",
    "optimizers.board_report": "optimizers.benchmark.leaderboard.board_report",
    "optimizers.branch_and_bound": "optimizers.benchmark.branch_and_bound",
    "optimizers.cli_args": "optimizers.cli.args",
    "optimizers.figures": "ua_env.viz.run_figures",
    "optimizers.ga": "optimizers.solvers.ga",
    "optimizers.ga_checkpoint": "optimizers.solvers.ga_checkpoint",
    # The old package also offered its command's names (main, parse_args ...).
    "optimizers.leaderboard": ("optimizers.benchmark.leaderboard", "optimizers.cli.leaderboard"),
    "optimizers.leaderboard.__main__": "optimizers.cli.leaderboard",
    "optimizers.leaderboard.cli": "optimizers.cli.leaderboard",
    "optimizers.mpc": ("optimizers.solvers.mpc.solver", "optimizers.solvers.mpc.nominal_solver"),
    "optimizers.mpc_batch": "optimizers.solvers.mpc.batch",
    "optimizers.mpc_estimation": "optimizers.solvers.mpc.estimation",
    "optimizers.mpc_prediction": "optimizers.solvers.mpc.prediction",
    "optimizers.mpc_settings": "optimizers.solvers.mpc.settings",
    "optimizers.ompl_db": "optimizers.benchmark.leaderboard.ompl_db",
    "optimizers.ompl_planners": "optimizers.solvers.ompl_planners",
    "optimizers.packaged_toml": "optimizers.common.packaged_toml",
    "optimizers.paper_draws": "optimizers.solvers.paper_draws",
    "optimizers.ppo": "optimizers.solvers.ppo",
    "optimizers.ppo.plan_demonstrations": "optimizers.cli.plan_demonstrations",
    "optimizers.ppo.selection": "optimizers.cli.ppo_selection",
    "optimizers.receding": "optimizers.solvers.receding",
    "optimizers.registry": "optimizers.solvers.registry",
    "optimizers.replay": "optimizers.cli.replay",
    "optimizers.reproduce": "optimizers.cli.reproduce",
    "optimizers.results": "optimizers.cli.results",
    "optimizers.rliable_stats": "optimizers.benchmark.rliable_stats",
    "optimizers.robust": "optimizers.solvers.robust",
    "optimizers.run_options": "optimizers.cli.run_options",
    "optimizers.suite": "optimizers.benchmark.suite",
    "optimizers.suite_robust": "optimizers.benchmark.suite_robust",
    "optimizers.suite_v2": "optimizers.benchmark.suite_v2",
    "optimizers.train_ga": "optimizers.cli.train_ga",
    "optimizers.train_ppo": "optimizers.cli.train_ppo",
    "optimizers.web_report": "optimizers.benchmark.leaderboard.web_report",
}


#: Short import paths that are *not* deprecated: the path -> the module it is. A module
#: that users reach by its name more than by its room (``python -m optimizers.trajopt``).
SHORT_PATHS: dict[str, str] = {
    "optimizers.trajopt": "optimizers.solvers.trajopt",
}


def moved_to(old: str) -> tuple[str, ...] | None:
    """Where the deprecated module path ``old`` went (one module, or the modules whose names
    it offered, the first its package), or None if it did not move."""
    if old in MOVED:
        new = MOVED[old]
        return new if isinstance(new, tuple) else (new,)
    parent = old.rpartition(".")[0]
    while parent and parent != __name__:
        if parent in MOVED:
            package = moved_to(parent)[0]
            return (f"{package}{old[len(parent) :]}",)
        parent = parent.rpartition(".")[0]
    return None


class _MergedModule(types.ModuleType):
    """An old module whose names now live in several modules (a package's library and its
    command): attributes are looked up in each, in order; submodules are the first's."""

    def __init__(self, name: str, sources: tuple[types.ModuleType, ...]) -> None:
        super().__init__(name, f"Deprecated: {', '.join(m.__name__ for m in sources)}.")
        self.__path__ = list(getattr(sources[0], "__path__", []))
        self.__all__ = [name for m in sources for name in getattr(m, "__all__", ())]
        self._sources = sources

    def __dir__(self) -> list[str]:
        return sorted({*super().__dir__(), *(name for m in self._sources for name in dir(m))})

    def __getattr__(self, name: str):
        for source in self.__dict__["_sources"]:
            if hasattr(source, name):
                return getattr(source, name)
        raise AttributeError(f"module {self.__name__!r} has no attribute {name!r}")


class _MovedModuleLoader(importlib.abc.Loader):
    """Loads an old path as the module at its new path (imported once, shared)."""

    def __init__(self, new: tuple[str, ...], deprecated: bool = True) -> None:
        self.new = new
        self.deprecated = deprecated

    def create_module(self, spec):
        if self.deprecated:
            warnings.warn(
                f"{spec.name} is deprecated: import {' or '.join(self.new)} "
                "(docs/architecture.md)",
                DeprecationWarning,
                stacklevel=4,
            )
        modules = tuple(importlib.import_module(name) for name in self.new)
        return modules[0] if len(modules) == 1 else _MergedModule(spec.name, modules)

    def exec_module(self, module) -> None:
        pass  # the new module ran when it was imported

    def get_code(self, fullname: str):
        # ``python -m <old path>`` runs the new module's code as __main__ (runpy asks this).
        return importlib.util.find_spec(self.new[0]).loader.get_code(self.new[0])


class _MovedModuleFinder(importlib.abc.MetaPathFinder):
    """Finds the deprecated paths of :data:`MOVED` (first on ``sys.meta_path``)."""

    def find_spec(self, fullname: str, path=None, target=None):
        if not fullname.startswith(f"{__name__}."):
            return None
        short = fullname in SHORT_PATHS
        new = (SHORT_PATHS[fullname],) if short else moved_to(fullname)
        if new is None or (real := importlib.util.find_spec(new[0])) is None:
            return None
        is_package = real.submodule_search_locations is not None
        return importlib.util.spec_from_loader(
            fullname, _MovedModuleLoader(new, deprecated=not short), is_package=is_package
        )


if not any(isinstance(finder, _MovedModuleFinder) for finder in sys.meta_path):
    sys.meta_path.insert(0, _MovedModuleFinder())
