"""Checks for values a user hands us: one place for "an integer, not a bool, in range" and
for "a bool, not anything truthy".

``True`` is an ``int`` in Python, so ``isinstance(x, int)`` lets ``horizon=True`` through as 1;
numpy integers are not ``int``. :func:`check_int` accepts Python and numpy integers, rejects
bools, floats (even whole ones) and everything else, and names the argument in its error.
"""

from __future__ import annotations

import numbers
import os
import re

import numpy as np

__all__ = [
    "as_array",
    "check_bool",
    "check_int",
    "check_number",
    "check_threads",
    "is_int",
    "max_threads",
]


def is_int(value: object) -> bool:
    """True for a Python or numpy integer that is not a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_)


def check_bool(name: str, value: object, *, error: type[Exception] = TypeError) -> bool:
    """Return ``value`` as a ``bool`` if it is one (Python or numpy), else raise ``error``.

    For switches such as ``virtual_force``: ``bool("no")`` is ``True``, so a string, a
    number or ``None`` must be refused rather than converted.
    """
    if not isinstance(value, bool | np.bool_):
        raise error(f"{name} must be True or False, got {value!r} of type {type(value).__name__}")
    return bool(value)


def check_int(
    name: str,
    value: object,
    *,
    minimum: int | None = None,
    maximum: int | None = None,
    error: type[Exception] = ValueError,
) -> int:
    """Return ``value`` as an ``int`` if it is an integer in [minimum, maximum], else raise.

    The message reads ``"<name> must be an integer >= 1, got 2.5"``; ``error`` picks the
    exception class (a ``ScenarioError`` for scenario files, say).
    """
    if minimum is not None and maximum is not None:
        wanted = f"an integer in [{minimum}, {maximum}]"
    elif minimum is not None:
        wanted = f"an integer >= {minimum}"
    elif maximum is not None:
        wanted = f"an integer <= {maximum}"
    else:
        wanted = "an integer"
    if not is_int(value):
        raise error(f"{name} must be {wanted}, got {value!r}")
    number = int(value)
    if (minimum is not None and number < minimum) or (maximum is not None and number > maximum):
        raise error(f"{name} must be {wanted}, got {number}")
    return number


def check_number(
    name: str,
    value: object,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    below: float | None = None,
    above: float | None = None,
    error: type[Exception] = ValueError,
) -> float:
    """Return ``value`` as a ``float`` if it is a finite real number (not a bool, not a
    string) in [minimum, maximum], else raise ``error`` naming ``name``:
    ``"alpha must be a number in [0, 1), got '0.5'"``.

    ``below`` and ``above`` are exclusive bounds: ``value < below`` and ``value > above``
    (``above=0``: a positive number, ``"rate must be a number in (0, inf), got 0"``). The
    message shows ``below`` (``above``) in place of ``maximum`` (``minimum``) if both are
    given; both are checked.
    """
    low = f"({above:g}" if above is not None else "(-inf" if minimum is None else f"[{minimum:g}"
    high = f"{below:g})" if below is not None else "inf)" if maximum is None else f"{maximum:g}]"
    bounded = not (low == "(-inf" and high == "inf)")
    wanted = f"a number in {low}, {high}" if bounded else "a finite number"
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise error(f"{name} must be {wanted}, got {value!r} of type {type(value).__name__}")
    number = float(value)
    if not (
        np.isfinite(number)
        and (minimum is None or number >= minimum)
        and (maximum is None or number <= maximum)
        and (below is None or number < below)
        and (above is None or number > above)
    ):
        raise error(f"{name} must be {wanted}, got {value!r}")
    return number


def as_array(name: str, values: object, dtype=None) -> np.ndarray:
    """``np.asarray(values, dtype)``, or a one-line ``ValueError`` that names the argument
    ``name``: numpy's own message for a ragged nested list (``[[0, 1], [2]]``) or an entry
    that is no number says which array it could not build, not whose."""
    try:
        return np.asarray(values, dtype=dtype)
    except (ValueError, TypeError) as exc:
        ragged = re.search(r"inhomogeneous shape after (\d+) dimension", str(exc))
        if ragged:
            depth = int(ragged.group(1))
            raise ValueError(
                f"{name} is a ragged nested list, not a rectangular array: its lists at "
                f"level {depth + 1} differ in length (or mix numbers and lists)"
            ) from None
        wanted = "numbers" if dtype is None else f"{np.dtype(dtype).name} numbers"
        first = str(exc).strip().splitlines()[0][:120] if str(exc).strip() else ""
        raise ValueError(f"{name} must be an array of {wanted}: {first}") from None


def max_threads() -> int:
    """The most threads a command or library call may ask for: the CPUs of this machine.
    (OpenMP aborts the process, not the call, when it cannot start 100 000 threads.)"""
    return os.cpu_count() or 1


def check_threads(name: str, value: object, *, error: type[Exception] = ValueError) -> int:
    """``value`` as a thread count in [1, :func:`max_threads`], else ``error`` naming ``name``."""
    if is_int(value) and int(value) > max_threads():
        raise error(
            f"{name} must be at most {max_threads()} (the CPUs of this machine), got {value!r}"
        )
    return check_int(name, value, minimum=1, error=error)
