"""Argument types every command of optimizers/ shares, in every room: each turns a string
into a checked number or path, or raises ``argparse.ArgumentTypeError``, which argparse
reports as a one-line usage error with exit code 2 (:class:`OneLineErrorParser` drops the
usage block). :mod:`optimizers.cli.args` re-exports them beside the commands' own checks;
a build script of a lower room (``python -m optimizers.benchmark.suite_v3``) imports them
from here, as a room may not import the one above it (docs/architecture.md).
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from ua_env.io.checks import max_threads

__all__ = [
    "DefaultsHelpFormatter",
    "MAX_CLUSTER_WORKERS",
    "OneLineErrorParser",
    "int_at_most",
    "max_processes",
    "non_negative_int",
    "number_in",
    "output_path",
    "positive_float",
    "positive_int",
    "process_count",
    "thread_count",
    "too_many_workers",
]


class DefaultsHelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """``--help`` with each option's default, ``(default: 100)``, except where there is
    nothing to show: flags (default ``False``) and options whose default the help text
    itself describes (default ``None``)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


class OneLineErrorParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line, ``prog: error: message``, exit 2,
    without the usage block argparse prints first (``--help`` still shows the usage)."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def _integer(text: str, what: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None


def positive_int(text: str) -> int:
    """An integer >= 1."""
    value = _integer(text, "a positive integer")
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def non_negative_int(text: str) -> int:
    """An integer >= 0 (a seed, say)."""
    value = _integer(text, "a non-negative integer")
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def int_at_most(maximum: int, why: str = ""):
    """An argument type: an integer in [1, ``maximum``]; ``why`` explains the limit in the
    message (``"rliable's bootstrap holds reps x entries numbers"``)."""

    def parse(text: str) -> int:
        value = positive_int(text)
        if value > maximum:
            reason = f" ({why})" if why else ""
            raise argparse.ArgumentTypeError(
                f"expected at most {maximum:,}{reason}, got {text!r}"
            )
        return value

    parse.__name__ = "integer"  # argparse names the type in its own messages
    return parse


def number_in(low: float, high: float, why: str = ""):
    """An argument type: a number in [``low``, ``high``]; ``why`` explains the range."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not low <= value <= high:  # NaN fails too
            reason = f" ({why})" if why else ""
            raise argparse.ArgumentTypeError(
                f"expected a number in [{low:g}, {high:g}]{reason}, got {text!r}"
            )
        return value

    parse.__name__ = "number"
    return parse


def thread_count(text: str) -> int:
    """A thread count: an integer in [1, the CPUs of this machine]. OpenMP, which torch and
    numba share, aborts the whole process when it cannot start the threads asked for."""
    value = positive_int(text)
    if value > max_threads():
        raise argparse.ArgumentTypeError(
            f"expected at most {max_threads()} threads (the CPUs of this machine), got {text!r}"
        )
    return value


#: Most workers of a Ray cluster one command asks for (``ua-leaderboard --backend ray
#: --address ...``), whose CPUs are not this machine's: a bound on a typo (``--workers
#: 100000`` would ask Ray for 100 000 CPUs) rather than on any cluster we know.
MAX_CLUSTER_WORKERS = 256


def max_processes() -> int:
    """The most worker processes a command starts on this machine: 4 per CPU. Each is a
    process of its own with numba's kernels and torch loaded (a few hundred MB); more than a
    few per core only share the cores and multiply the memory, and ``--jobs 100000`` would
    fork until the machine runs out of it."""
    return 4 * (os.cpu_count() or 1)


def too_many_workers(value: int, *, cluster: bool = False) -> str | None:
    """Why ``value`` worker processes are too many (None: they are not): more than
    :func:`max_processes` on this machine, or than :data:`MAX_CLUSTER_WORKERS` on a Ray
    cluster (``cluster``)."""
    if cluster:
        limit, where = MAX_CLUSTER_WORKERS, "on a Ray cluster"
    else:
        limit, where = max_processes(), f"4 per CPU of this machine's {os.cpu_count() or 1}"
    if value > limit:
        return f"expected at most {limit:,} workers ({where}), got {value:,}"
    return None


def process_count(text: str) -> int:
    """``--jobs``: worker processes on this machine, an integer in [1, :func:`max_processes`]."""
    value = positive_int(text)
    problem = too_many_workers(value)
    if problem:
        raise argparse.ArgumentTypeError(problem)
    return value


def output_path(text: str) -> Path:
    """An output path: not empty (``Path("")`` is the current folder, which nobody means)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected a path, got {text!r}")
    return Path(text)
