"""Reading the text files and strings a user hands us (scenario TOML, submissions, settings,
``result.json``) so that every way they can be wrong is a one-line error naming it.

Without these, a directory or a symlink loop passed as a file reads as "does not exist", a
FIFO blocks the reader forever and ``/dev/zero`` fills the memory, a non-UTF-8 byte raises
``UnicodeDecodeError``, a document nested a few thousand levels deep
raises ``RecursionError`` (thousands of traceback lines), JSON's ``NaN`` and ``Infinity``
are accepted although they are not JSON, and a key given twice silently keeps the last.

Each function takes ``error``, the exception class to raise (a ``ScenarioError`` for
scenario files, a ``SubmissionError`` for submissions, ...); a file that does not exist
raises ``FileNotFoundError`` whatever ``error`` is, as before.
"""

from __future__ import annotations

import errno
import itertools
import json
import os
import re
import stat
import sys
from pathlib import Path
from typing import IO, Any

from ua_env.io.owned import file_kind

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "MAX_INPUT_BYTES",
    "MAX_NESTING",
    "open_input",
    "parse_json",
    "parse_toml",
    "read_file_bytes",
    "read_text_file",
]

#: How deep arrays and tables (objects) may nest in a TOML or JSON input. Every format of
#: ua-env nests at most four levels (a polygon's vertices in a scenario in a result file);
#: the parsers themselves recurse, and give up with a ``RecursionError`` near 1,000 levels.
MAX_NESTING = 64
#: The largest file :func:`read_text_file` and :func:`read_file_bytes` read, in bytes
#: (64 MiB). The largest file of ua-env a user hands back is a long run's ``result.json``
#: or a GA checkpoint, a few MiB; a scenario is a few KiB.
MAX_INPUT_BYTES = 64 * 2**20


def _refuse(name: str, exc: OSError, error: type[Exception]) -> Exception:
    if isinstance(exc, FileNotFoundError):
        return FileNotFoundError(f"{name} does not exist")
    if exc.errno == errno.ELOOP:
        return error(f"{name} is a symbolic link loop")
    return error(f"cannot read {name}: {os.strerror(exc.errno or 0) or exc}")


def open_input(
    path: str | Path,
    *,
    what: str = "file",
    error: type[Exception] = ValueError,
    max_bytes: int | None = MAX_INPUT_BYTES,
) -> IO[bytes]:
    """Open the user's file ``path`` for reading in binary, refusing before a byte is read
    what could hang or exhaust the reader: anything but a regular file (a directory, a
    FIFO, a socket, a device such as ``/dev/zero``) and a file over ``max_bytes``
    (``None``: no cap, for a reader that streams). ``what`` names it in the messages.

    The file is checked with ``os.stat`` first and opened with ``O_NONBLOCK`` (a FIFO put
    in its place between the two cannot block the open), then checked again on the open
    descriptor. Raises ``error`` with one line, or ``FileNotFoundError``.
    """
    path = Path(path)
    name = f"{what} {str(path)!r}"
    try:
        info = os.stat(path)
        if stat.S_ISREG(info.st_mode):
            fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
            info = os.fstat(fd)
        else:
            fd = None
    except OSError as exc:
        raise _refuse(name, exc, error) from None
    try:
        if not stat.S_ISREG(info.st_mode):
            kind = file_kind(info.st_mode)
            raise error(f"{name} is {kind}, not a file" if stat.S_ISDIR(info.st_mode) else
                        f"{name} is {kind}, not a regular file")  # fmt: skip
        if max_bytes is not None and info.st_size > max_bytes:
            raise error(
                f"{name} is {info.st_size:,} bytes; at most {max_bytes:,} are read "
                f"({max_bytes // 2**20} MiB)"
            )
        return os.fdopen(fd, "rb")
    except BaseException:
        if fd is not None:
            os.close(fd)
        raise


def read_file_bytes(
    path: str | Path,
    *,
    what: str = "file",
    error: type[Exception] = ValueError,
    max_bytes: int = MAX_INPUT_BYTES,
) -> bytes:
    """The bytes of the user's file ``path``, with the refusals of :func:`open_input`
    (also of a file that grew past ``max_bytes`` while it was read)."""
    with open_input(path, what=what, error=error, max_bytes=max_bytes) as handle:
        try:
            data = handle.read(max_bytes + 1)
        except OSError as exc:
            raise _refuse(f"{what} {str(path)!r}", exc, error) from None
    if len(data) > max_bytes:
        raise error(f"{what} {str(path)!r} holds more than {max_bytes:,} bytes")
    return data


def read_text_file(
    path: str | Path,
    *,
    what: str = "file",
    error: type[Exception] = ValueError,
    max_bytes: int = MAX_INPUT_BYTES,
) -> str:
    """The UTF-8 text of ``path``; ``what`` names it in the messages (``"scenario file"``).

    The refusals of :func:`open_input` apply (not a regular file, over ``max_bytes``), and
    text that is not UTF-8 is refused naming the first bad byte and its offset.
    """
    data = read_file_bytes(path, what=what, error=error, max_bytes=max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(
            f"{what} {str(path)!r} is not UTF-8 text: byte 0x{exc.object[exc.start]:02x} at "
            f"offset {exc.start}"
        ) from None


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


# A JSON string: quotes around anything but a quote or a backslash, or an escape.
_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_BRACKET = re.compile(r"[\[\]{}]")


def _json_nesting(text: str) -> int:
    """:func:`_nesting` for JSON, the strings cut out by a regex and only the brackets
    walked: a fifth of the per-character loop's time, less than ``json.loads`` itself (a
    12 kB results.jsonl row: 0.26 ms against 1.3 ms)."""
    steps = (1 if b in "[{" else -1 for b in _BRACKET.findall(_JSON_STRING.sub("", text)))
    return max(itertools.accumulate(steps, initial=0))


def _check_nesting(text: str, source: str, error: type[Exception], *, toml: bool) -> None:
    # str.count runs in C: a text with fewer brackets than the limit cannot nest past it,
    # which spares the character loop below for every ordinary input (a results.jsonl row).
    if text.count("[") + text.count("{") <= MAX_NESTING:
        return
    depth = _nesting(text, toml=toml) if toml else _json_nesting(text)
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
