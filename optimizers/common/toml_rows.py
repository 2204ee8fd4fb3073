"""Write the project's data files of many rows as TOML a diff can read: one row a line.

``tomli_w`` spreads every array over one line per element, so a demonstration set of 200
plans of 20 genes became 5 000 lines, and a diff of two versions showed genes, not plans.
The writers here put each value on one line, with the same text as JSON for the value
types these files hold (bools, ints, finite floats, strings and lists of them): JSON and
TOML spell them alike, and a value of any other type, or a NaN or an infinity (no TOML
spelling the readers accept), is refused rather than written wrong.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

__all__ = ["array_of_tables", "inline_table", "toml_value"]


def toml_value(value: Any) -> str:
    """``value`` as one line of TOML. Raises ``ValueError`` for a type these files do not
    hold or a float that is not finite."""
    if isinstance(value, bool | int | str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"cannot write {value!r} to a data file: not a finite number")
        return repr(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(item) for item in value) + "]"
    raise ValueError(f"cannot write a {type(value).__name__} to a data file: {value!r}")


def _key(key: str) -> str:
    # A bare key where TOML allows one, a quoted key otherwise.
    bare = key and all(c.isascii() and (c.isalnum() or c in "-_") for c in key)
    return key if bare else json.dumps(key, ensure_ascii=False)


def _pairs(table: Mapping[str, Any]) -> list[str]:
    return [f"{_key(k)} = {toml_value(v)}" for k, v in table.items()]


def inline_table(table: Mapping[str, Any]) -> str:
    """``table`` as a one-line TOML inline table."""
    return "{" + ", ".join(_pairs(table)) + "}"


def array_of_tables(
    top: Mapping[str, Any], name: str, rows: Iterable[Mapping[str, Any]],
    *, comments: Sequence[str] = (),
) -> str:  # fmt: skip
    """The text of a file whose keys ``top`` come first and whose ``rows`` follow as
    ``[[name]]`` tables, a key a line; ``comments`` open the file as ``#`` lines.

    ``tomllib.loads`` of the text gives ``{**top, name: [dict(row) for row in rows]}``
    (``tests/test_toml_rows.py``)."""
    lines = [f"# {line}" for line in comments]
    lines += _pairs(top)
    for row in rows:
        lines += ["", f"[[{_key(name)}]]", *_pairs(row)]
    return "\n".join(lines) + "\n"
