"""A run's record files, written the same way by every command: JSON (atomic, non-finite
numbers as ``null``, since JSON has no infinity), CSV tables (atomic), and the facts of the
run that every record carries: the package versions and the command line.
"""

from __future__ import annotations

import csv
import io
import json
import math
import platform
import sys
from collections.abc import Iterable, Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

from ua_env.io.atomic import atomic_write_text

__all__ = ["command_line", "package_versions", "write_csv", "write_json"]

_PACKAGES = ("ua-env", "numpy", "numba", "gymnasium", "pymunk", "deap", "stable-baselines3",
             "sb3-contrib", "torch", "matplotlib", "ray")  # fmt: skip


def package_versions() -> dict[str, str]:
    """Versions of Python and of the packages that shape a result."""
    versions = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return versions


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return _jsonable(value.tolist())
    return value


def write_json(path: str | Path, data: Mapping[str, Any]) -> Path:
    """Write ``data`` as indented JSON, atomically (:mod:`ua_env.io.atomic`)."""
    text = json.dumps(_jsonable(data), indent=2, allow_nan=False) + "\n"
    return atomic_write_text(path, text)


def write_csv(path: str | Path, rows: Iterable[Mapping[str, Any]]) -> Path:
    """Write dict rows as CSV with a header taken from the first row, atomically."""
    rows = list(rows)
    handle = io.StringIO(newline="")
    if rows:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return atomic_write_text(path, handle.getvalue())


def command_line() -> str:
    """The command that is running, for the record."""
    return " ".join([Path(sys.argv[0]).name, *sys.argv[1:]])
