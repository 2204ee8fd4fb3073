"""The kernel cache's key covers everything compiled code reads.

:mod:`ua_env.physics.jit` names numba's cache folder by a fingerprint of the kernel sources
only (the modules that import its decorators), so that an edit elsewhere keeps the compiled
kernels. That is sound only while compiled code reads module-level values (constants, other
compiled functions, modules' attributes) from those files alone: numba freezes a global's
value into the machine code, so a constant defined in an unfingerprinted module could change
without a recompile. These tests read every compiled function's globals and find where each
is assigned.
"""

from __future__ import annotations

import ast
import importlib
import pkgutil
import sys
import types
from pathlib import Path

import pytest
from numba.core.registry import CPUDispatcher

import ua_env
from ua_env.physics.jit import kernel_sources

PACKAGE = Path(ua_env.__file__).resolve().parent


def _module_of(path: Path) -> str:
    parts = path.resolve().relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _all_modules() -> dict[str, types.ModuleType]:
    found = {}
    for info in pkgutil.walk_packages([str(PACKAGE)], "ua_env."):
        found[info.name] = importlib.import_module(info.name)
    return found


def _names_read(code: types.CodeType) -> set[str]:
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _names_read(const)
    return names


def _assigning_module(module: str, name: str) -> str:
    """The module whose top level binds ``name`` as seen from ``module``, following
    ``from X import name`` through the package (a re-export is not the origin)."""
    path = Path(sys.modules[module].__file__)
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.ImportFrom):
            for alias in node.names:
                if (alias.asname or alias.name) != name:
                    continue
                source = node.module or ""
                if node.level:
                    base = module.split(".")
                    keep = len(base) - node.level + (path.name == "__init__.py")
                    source = ".".join(base[:keep] + ([node.module] if node.module else []))
                if source.startswith("ua_env"):
                    return _assigning_module(source, alias.name)
                return source
    return module


def _compiled_functions() -> list[tuple[str, CPUDispatcher]]:
    return sorted(
        (f"{name}.{attr}", value)
        for name, module in _all_modules().items()
        for attr, value in vars(module).items()
        if isinstance(value, CPUDispatcher) and value.py_func.__module__ == name
    )


FINGERPRINTED = {_module_of(path) for path in kernel_sources()}
COMPILED = _compiled_functions()


def test_there_are_compiled_functions_and_kernel_sources():
    assert len(COMPILED) > 50
    assert {"ua_env.physics.integrator", "ua_env.rollouts.batch", "ua_env.envs.episodes"} <= (
        FINGERPRINTED
    )
    # Modules without compiled code are outside the key: editing them keeps the cache.
    assert not {"ua_env.envs.env", "ua_env.scenarios.definition", "ua_env.viz.plotting"} & (
        FINGERPRINTED
    )


def test_every_compiled_function_lives_in_a_kernel_source():
    outside = [name for name, fn in COMPILED if fn.py_func.__module__ not in FINGERPRINTED]
    assert not outside, f"compiled functions in unfingerprinted modules: {outside}"


@pytest.mark.parametrize("name", [name for name, _ in COMPILED])
def test_compiled_code_reads_globals_only_from_kernel_sources(name):
    fn = dict(COMPILED)[name].py_func
    module = fn.__module__
    for global_name in sorted(_names_read(fn.__code__)):
        if global_name not in fn.__globals__:
            continue  # an attribute name or a builtin
        value = fn.__globals__[global_name]
        if isinstance(value, CPUDispatcher):
            origin = value.py_func.__module__
        elif isinstance(value, types.ModuleType):
            origin = value.__name__
        else:
            origin = _assigning_module(module, global_name)
        if origin.split(".")[0] == "ua_env":
            assert origin in FINGERPRINTED, (
                f"{name} reads {global_name} from {origin}, which the kernel cache's "
                "fingerprint does not cover"
            )


def test_the_assigning_module_follows_re_exports(tmp_path):
    # A name imported from a re-exporting module resolves to where it is assigned.
    assert _assigning_module("ua_env.physics.integrator", "advance") == (
        "ua_env.physics.integrator"
    )
    assert _assigning_module("ua_env.envs.episodes", "penalised_score") == (
        "ua_env.physics.outcome"
    )
