"""A guard for large allocations: refuse, with a message naming the size, an array that
would take more than half the memory available, before allocating it.

numpy allocates lazily, so a too-large request is not refused at once: the pages fill as
the work writes them, the machine swaps and the out-of-memory killer ends the process (or
another one) with no word on what was asked. ``simulate_batch(..., trajectories=True)`` on
10^6 rows and ``ua-replay --size 50000`` are such requests; both call
:func:`check_allocation` first.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["MEMORY_FRACTION", "ResourceLimitError", "available_memory", "check_allocation"]

#: The share of the available memory one request may take.
MEMORY_FRACTION = 0.5


class ResourceLimitError(ValueError):
    """A request that exceeds a documented resource limit; the message names both."""


def available_memory() -> int | None:
    """Bytes of memory available to new allocations without swapping: ``MemAvailable`` of
    ``/proc/meminfo`` (Linux), else the free physical pages (``os.sysconf``), else None."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return None


def _size(nbytes: float) -> str:
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if nbytes < 1024 or unit == "PiB":
            return f"{nbytes:.0f} {unit}" if unit == "bytes" else f"{nbytes:.1f} {unit}"
        nbytes /= 1024
    raise AssertionError("unreachable")


def check_allocation(what: str, nbytes: float, *, available: int | None = None) -> None:
    """Raise :class:`ResourceLimitError` if ``what`` (``"the trajectories of 10^6 rows"``)
    needs more than :data:`MEMORY_FRACTION` of the available memory.

    ``available`` defaults to :func:`available_memory`; where that is unknown, nothing is
    refused.
    """
    available = available_memory() if available is None else available
    if available is None:
        return
    if nbytes > MEMORY_FRACTION * available:
        raise ResourceLimitError(
            f"{what} would take {_size(nbytes)}, more than half of the {_size(available)} "
            "of memory available"
        )
