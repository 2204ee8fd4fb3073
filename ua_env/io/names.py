"""Names that become paths: a scenario's ``name`` in a default output folder
(``runs/ga-<name>-seed0``), a suite scenario's id in a figure's file name
(``motion-<id>.png``). A name is a label, never a path: :func:`safe_file_name` turns any
name into one file-name component that stays inside the folder it is joined to.

The choice is to sanitise, not to refuse: a scenario called ``arm/v2`` or ``Ω-test`` is a
valid scenario, and its name only labels the run, so refusing it would stop a good run for
the sake of a folder name the user did not ask for (``--out`` names any folder exactly).
The rule:

* a name made only of letters, digits and ``. _ - +`` that does not start with a dot and
  fits in :data:`MAX_NAME_BYTES` UTF-8 bytes is kept as it is, so every built-in name and
  every ordinary one gives the folder it always gave;
* any other name has each other character (``/``, ``\\``, NUL, a newline, a control or
  space character, ``$`` ...) replaced by ``_``, a leading dot replaced by ``_`` (so no
  ``.``, ``..`` or hidden file), is cut to fit, and gets ``-`` and 8 hex digits of the
  SHA-256 of the original name appended, so that two names that differ (``a/b`` and
  ``a_b``, two long names with one start) never share a file;
* the empty name becomes ``_`` and the same suffix.

A name is also a label in tables, logs and terminals, where a newline or an escape
sequence breaks the row or the screen: :func:`check_label` refuses control characters in a
name where it is defined (a scenario's ``name``), once for every consumer.
"""

from __future__ import annotations

import hashlib
import re
import unicodedata

__all__ = ["MAX_NAME_BYTES", "check_label", "safe_file_name"]

#: The longest component :func:`safe_file_name` returns, in UTF-8 bytes: well inside the
#: 255 of Linux and macOS file systems, leaving room for the prefix and suffix a command
#: adds (``ga-``, ``-ctm-seed123``, ``.png``).
MAX_NAME_BYTES = 96

_HASH_CHARS = 8
# \w is Unicode letters and digits and "_"; a control, format or space character is not.
_UNSAFE = re.compile(r"[^\w.+-]")


def _cut(text: str, limit: int) -> str:
    """The longest start of ``text`` that fits in ``limit`` UTF-8 bytes."""
    encoded = text.encode("utf-8")
    return encoded[:limit].decode("utf-8", "ignore") if len(encoded) > limit else text


def safe_file_name(name: str) -> str:
    """``name`` as one safe file-name component (the rule is in the module's docstring).

    ``safe_file_name("paper") == "paper"``; ``safe_file_name("../etc")`` is
    ``"_._etc-<8 hex digits>"``, one file name wherever it is joined.
    Raises ``TypeError`` for anything but a ``str``.
    """
    if not isinstance(name, str):
        raise TypeError(f"a name must be a string, got {name!r} of type {type(name).__name__}")
    cleaned = _UNSAFE.sub("_", name)
    if cleaned.startswith("."):
        cleaned = "_" + cleaned[1:]
    if cleaned and cleaned == name and len(name.encode("utf-8")) <= MAX_NAME_BYTES:
        return name
    # surrogatepass: a str from a file system can hold lone surrogates, which still hash
    digest = hashlib.sha256(name.encode("utf-8", "surrogatepass")).hexdigest()[:_HASH_CHARS]
    return f"{_cut(cleaned, MAX_NAME_BYTES - _HASH_CHARS - 1) or '_'}-{digest}"


# Cc: C0/C1 controls (newline, tab, ESC); Cf: format characters (bidi overrides, zero
# widths); Zl, Zp: the line and paragraph separators.
_CONTROL_CATEGORIES = frozenset({"Cc", "Cf", "Zl", "Zp"})


def check_label(what: str, name: object, *, error: type[Exception] = ValueError) -> str:
    """Return ``name`` if it is a string free of control and format characters (a newline,
    a tab, ESC, a bidi override), else raise ``error`` naming ``what`` and the first such
    character: a name is printed into tables, CSV and terminals, where those break the row
    or the screen."""
    if not isinstance(name, str):
        raise error(f"{what} must be a string, got {name!r} of type {type(name).__name__}")
    for i, char in enumerate(name):
        if unicodedata.category(char) in _CONTROL_CATEGORIES:
            raise error(
                f"{what} must not hold control characters, got {name!r} "
                f"({ascii(char)} at position {i})"
            )
    return name
