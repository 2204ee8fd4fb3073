"""Every documented public name imports from its documented place.

The places are read from the docs themselves, so a name moved in the code and not in the
docs (or the other way round) fails here: ``ua_env.__all__``, and every ``autofunction``,
``autoclass``, ``autoexception`` and ``automodule ... :members:`` entry of docs/api.md that
names ua_env. (The ``optimizers`` entries are the solvers' own; tests/test_solvers.py and
friends import them.)
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

import ua_env

API = Path(__file__).resolve().parent.parent / "docs" / "api.md"
_DIRECTIVE = re.compile(r"^\.\. auto(\w+):: (\S+)\s*$")
_MEMBERS = re.compile(r"^\s+:members: (.+)$")


def _documented() -> list[tuple[str, str | None]]:
    """(module, name) pairs from docs/api.md; name None for a module documented whole."""
    found: list[tuple[str, str | None]] = []
    lines = API.read_text(encoding="utf-8").splitlines()
    for i, line in enumerate(lines):
        match = _DIRECTIVE.match(line)
        if not match or not match.group(2).startswith("ua_env"):
            continue
        kind, target = match.groups()
        if kind == "module":
            found.append((target, None))
        else:
            module, _, name = target.rpartition(".")
            found.append((module, name))
        members = _MEMBERS.match(lines[i + 1]) if i + 1 < len(lines) else None
        if members:
            found += [(target, m.strip()) for m in members.group(1).split(",")]
    return found


def _resolve(dotted: str):
    """A module, or an attribute of one (``ua_env.Scenario`` -> the class)."""
    try:
        return importlib.import_module(dotted)
    except ModuleNotFoundError:
        module, _, name = dotted.rpartition(".")
        return getattr(_resolve(module), name)


def test_the_docs_are_read():
    pairs = _documented()
    assert ("ua_env", "simulate") in pairs
    assert ("ua_env.physics.integrator", "advance") in pairs
    assert ("ua_env.viz.plotting", None) in pairs
    assert len(pairs) > 60


@pytest.mark.parametrize("name", ua_env.__all__)
def test_every_name_in_all_imports_from_ua_env(name):
    namespace: dict = {}
    exec(f"from ua_env import {name}", namespace)  # the import statement a user writes
    assert namespace[name] is getattr(ua_env, name)


@pytest.mark.parametrize(("where", "name"), _documented(), ids=lambda v: str(v))
def test_every_documented_name_is_at_its_documented_place(where, name):
    if name is None:
        importlib.import_module(where)
        return
    owner = _resolve(where)
    assert hasattr(owner, name), f"docs/api.md documents {where}.{name}, which does not exist"


def test_the_old_import_paths_still_work():
    from ua_env.envs.sb3_vec_env import UnderactuatedAvoidVecEnv
    from ua_env.sb3_vec_env import UnderactuatedAvoidVecEnv as Shim
    from ua_env.scenarios.scenario import Scenario, load_scenario, save_scenario, tomllib
    from ua_env.viz.plotting import plot_comparison, plot_joint_angles, plot_motion_diagram
    from ua_env.viz.render import COLORS, ArmRenderer, render_frames, save_animation

    assert Shim is UnderactuatedAvoidVecEnv
    assert Scenario is ua_env.Scenario and load_scenario is ua_env.load_scenario
    assert save_scenario is ua_env.save_scenario and hasattr(tomllib, "loads")
    assert all(callable(f) for f in (plot_comparison, plot_joint_angles, plot_motion_diagram))
    assert all(callable(f) for f in (ArmRenderer, render_frames, save_animation)) and COLORS
