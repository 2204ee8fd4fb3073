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

__all__ = ["command_line", "markdown_text", "package_versions", "write_csv", "write_json"]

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


#: What a spreadsheet reads as a formula at the start of a cell (``=HYPERLINK(...)``).
_FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")


def _inert(value: Any) -> Any:
    """A text cell that a spreadsheet would run as a formula, with ``'`` in front (the
    OWASP rule for CSV injection); numbers, negative ones too, are written as they are."""
    if isinstance(value, str) and value.startswith(_FORMULA_STARTS):
        return "'" + value
    return value


def write_csv(path: str | Path, rows: Iterable[Mapping[str, Any]]) -> Path:
    """Write dict rows as CSV with a header taken from the first row, atomically. A text
    cell that starts as a formula would (``=``, ``+``, ``-``, ``@``) gets a ``'`` first."""
    rows = [{_inert(k): _inert(v) for k, v in row.items()} for row in rows]
    handle = io.StringIO(newline="")
    if rows:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return atomic_write_text(path, handle.getvalue())


_MARKDOWN_ESCAPES = str.maketrans({"\\": "\\\\", "|": "\\|", "<": "\\<", ">": "\\>",
                                   "\n": " ", "\r": " "})  # fmt: skip


def markdown_text(text: object) -> str:
    """``text`` (a name: the user's) as literal Markdown inline text, for every page a
    command writes: a ``|`` does not end a table cell, a ``<`` does not open raw HTML
    (GitHub renders the page), a newline does not end the row."""
    return str(text).translate(_MARKDOWN_ESCAPES)


def command_line() -> str:
    """The command that is running, for the record."""
    return " ".join([Path(sys.argv[0]).name, *sys.argv[1:]])
