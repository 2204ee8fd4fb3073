"""The scenario of a leaderboard entry, ``"SUITE:ID"``, for the rooms below the benchmark.

A PPO run or demonstration set may name its scenario as an entry of a leaderboard suite
(``ua-robust-v2:middle-circle-physical``). The suites are read by
:mod:`optimizers.benchmark.suite`, a room above the solvers (docs/architecture.md), which
the solvers may not import; so that module registers its reader here when it is imported
(every command that takes an entry imports it), and :func:`entry_scenario` asks it.
"""

from __future__ import annotations

from collections.abc import Callable

from ua_env.scenarios.scenario import Scenario

__all__ = ["entry_scenario", "register_entry_reader", "split_entry"]

_reader: Callable[[str, str], Scenario] | None = None


def register_entry_reader(reader: Callable[[str, str], Scenario]) -> None:
    """Make ``reader(suite, entry_id)`` the one :func:`entry_scenario` asks (it raises a
    one-line ``ValueError`` for an unknown suite or entry)."""
    global _reader
    _reader = reader


def split_entry(entry: str) -> tuple[str, str]:
    """``(SUITE, ID)`` of ``entry``, ``"SUITE:ID"`` (the suite a packaged name or a suite
    file, which may hold colons itself); a one-line ``ValueError`` if it is not that."""
    suite, sep, entry_id = entry.rpartition(":")
    if not sep or not suite or not entry_id:
        raise ValueError(f"expected SUITE:ID (e.g. ua-robust-v2:paper-physical), got {entry!r}")
    return suite, entry_id


def entry_scenario(entry: str) -> Scenario:
    """The scenario of ``entry``, ``"SUITE:ID"``: entry ID of leaderboard suite SUITE (a
    packaged name or a suite file); a one-line ``ValueError`` naming what is wrong."""
    suite, entry_id = split_entry(entry)
    if _reader is None:
        raise ValueError(f"{entry!r} names a leaderboard entry: import optimizers.benchmark.suite "
                         "first, which reads the suites")  # fmt: skip
    return _reader(suite, entry_id)
