"""The OMPL library as :mod:`optimizers.solvers.ompl_planners` uses it: its import (the
``planning`` extra, with an error that names the extra), its version for a result's
``extra`` and its global log level for a block of calls."""

from __future__ import annotations

from contextlib import contextmanager
from importlib.metadata import PackageNotFoundError, version

__all__ = ["import_ompl", "ompl_log_level", "ompl_version"]


def import_ompl():
    """``(ompl.base, ompl.control, ompl.util)``, or an ImportError naming the extra."""
    try:
        from ompl import base, control, util
    except ImportError as exc:
        raise ImportError(
            "the OMPL planners need the `planning` extra: pip install 'ua-env[planning]' "
            f"(import ompl failed: {exc})"
        ) from exc
    return base, control, util


def ompl_version() -> str:
    """The installed ``ompl`` package's version, or ``"unknown"`` without its metadata."""
    try:
        return version("ompl")
    except PackageNotFoundError:  # pragma: no cover - ompl importable but not installed
        return "unknown"


@contextmanager
def ompl_log_level(util, level):
    """OMPL's (global) log level set to ``level`` for the block, then restored."""
    previous = util.getLogLevel()
    util.setLogLevel(level)
    try:
        yield
    finally:
        util.setLogLevel(previous)
