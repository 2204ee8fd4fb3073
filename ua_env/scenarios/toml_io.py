"""Scenario files: the built-in TOML files of this folder, :func:`load_scenario` and
:func:`save_scenario`. The file format is documented in ``docs/scenario_format.md``."""

from __future__ import annotations

import sys
from importlib import resources
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

import tomli_w

from ua_env.io.atomic import atomic_write_text
from ua_env.io.text_input import parse_toml, read_text_file
from ua_env.scenarios.definition import Scenario
from ua_env.scenarios.parts import ScenarioError

__all__ = ["builtin_scenarios", "load_scenario", "save_scenario", "tomllib"]


def builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped with ua-env (the files in ``ua_env/scenarios``)."""
    folder = resources.files("ua_env") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_scenario(name_or_path: str | Path | Scenario) -> Scenario:
    """Load a built-in scenario by name (``"paper"``) or a scenario TOML file by path.

    A :class:`Scenario` passes through unchanged, so every API that takes a scenario
    accepts a name, a path or the object itself.
    """
    if isinstance(name_or_path, Scenario):
        return name_or_path
    if not isinstance(name_or_path, str | Path):
        raise TypeError(
            f"expected a scenario name, a path or a Scenario, got {type(name_or_path).__name__}"
        )
    text_name = str(name_or_path)
    path = Path(name_or_path)
    if text_name in builtin_scenarios():
        resource = resources.files("ua_env") / "scenarios" / f"{text_name}.toml"
        text, source = resource.read_text(encoding="utf-8"), f"built-in scenario {text_name!r}"
    elif path.suffix == ".toml" or path.exists() or path.is_symlink():
        text = read_text_file(path, what="scenario file", error=ScenarioError)
        source = str(path)
    else:
        raise ScenarioError(
            f"unknown scenario {text_name!r}: not a built-in ({', '.join(builtin_scenarios())}) "
            "and not a .toml file"
        )
    data = parse_toml(text, source, error=ScenarioError)
    return Scenario.from_dict(data, source=source)


def save_scenario(scenario: Scenario, path: str | Path) -> Path:
    """Write ``scenario`` as TOML to ``path``; :func:`load_scenario` reads it back equal."""
    return atomic_write_text(Path(path), tomli_w.dumps(scenario.to_dict()))
