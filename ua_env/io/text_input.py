"""Reading the text files and strings a user hands us (scenario TOML, submissions, settings,
``result.json``) so that every way they can be wrong is a one-line error naming it.

Without these, a directory or a symlink loop passed as a file reads as "does not exist", a
non-UTF-8 byte raises ``UnicodeDecodeError``, a document nested a few thousand levels deep
raises ``RecursionError`` (thousands of traceback lines), JSON's ``NaN`` and ``Infinity``
are accepted although they are not JSON, and a key given twice silently keeps the last.

Each function takes ``error``, the exception class to raise (a ``ScenarioError`` for
scenario files, a ``SubmissionError`` for submissions, ...); a file that does not exist
raises ``FileNotFoundError`` whatever ``error`` is, as before.
"""

from __future__ import annotations

import errno
import json
import os
import sys
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = ["MAX_NESTING", "parse_json", "parse_toml", "read_text_file"]

#: How deep arrays and tables (objects) may nest in a TOML or JSON input. Every format of
#: ua-env nests at most four levels (a polygon's vertices in a scenario in a result file);
#: the parsers themselves recurse, and give up with a ``RecursionError`` near 1,000 levels.
MAX_NESTING = 64


def read_text_file(
    path: str | Path, *, what: str = "file", error: type[Exception] = ValueError
) -> str:
    """The UTF-8 text of ``path``; ``what`` names it in the messages (``"scenario file"``)."""
    path = Path(path)
    name = f"{what} {str(path)!r}"
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FileNotFoundError(f"{name} does not exist") from None
    except IsADirectoryError:
        raise error(f"{name} is a directory, not a file") from None
    except UnicodeDecodeError as exc:
        raise error(
            f"{name} is not UTF-8 text: byte 0x{exc.object[exc.start]:02x} at offset {exc.start}"
        ) from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise error(f"{name} is a symbolic link loop") from None
        raise error(f"cannot read {name}: {os.strerror(exc.errno or 0) or exc}") from None


def _nesting(text: str, *, toml: bool) -> int:
    """The deepest bracket nesting of ``text``, brackets in strings (and TOML comments) left
    out. An unbalanced text is left to the parser to report."""
    depth = deepest = 0
    quote = ""  # the quote character of the string we are in, if any
    escaped = comment = False
    for char in text:
        if comment:
            comment = char != "\n"
        elif quote:
            if escaped:
                escaped = False
            elif char == "\\" and quote == '"':  # TOML's 'literal' strings have no escapes
                escaped = True
            elif char == quote or (char == "\n" and toml):
                quote = ""
        elif char == '"' or (toml and char == "'"):
            quote = char
        elif toml and char == "#":
            comment = True
        elif char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


def _check_nesting(text: str, source: str, error: type[Exception], *, toml: bool) -> None:
    depth = _nesting(text, toml=toml)
    if depth > MAX_NESTING:
        raise error(f"{source} nests {depth} levels deep; at most {MAX_NESTING} are allowed")


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(key)
        out[key] = value
    return out


class _DuplicateKey(Exception):
    pass


def _no_constant(name: str) -> Any:
    raise _NotJson(name)


class _NotJson(Exception):
    pass


def parse_json(text: str, source: str, *, error: type[Exception] = ValueError) -> Any:
    """``text`` as strict JSON: no ``NaN``/``Infinity``, no key given twice in an object,
    nesting at most :data:`MAX_NESTING` deep. ``source`` names the input in the message."""
    _check_nesting(text, source, error, toml=False)
    try:
        return json.loads(text, object_pairs_hook=_unique_keys, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise error(f"{source} is not valid JSON: {exc}") from None
    except _DuplicateKey as exc:
        raise error(f"{source} gives the key {exc.args[0]!r} twice in one object") from None
    except _NotJson as exc:
        raise error(f"{source} is not valid JSON: {exc.args[0]} is not a JSON number") from None
    except RecursionError:  # the nesting check makes this unreachable; kept as a backstop
        raise error(f"{source} nests too deeply") from None


def parse_toml(text: str, source: str, *, error: type[Exception] = ValueError) -> dict[str, Any]:
    """``text`` as TOML, nesting at most :data:`MAX_NESTING` deep (TOML itself forbids a key
    given twice). ``source`` names the input in the message."""
    _check_nesting(text, source, error, toml=True)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{source} is not valid TOML: {exc}") from None
    except RecursionError:  # the nesting check makes this unreachable; kept as a backstop
        raise error(f"{source} nests too deeply") from None
