"""An output folder, checked before any work starts and held by one run at a time.

Every command that writes a folder (``ua-train-ga``, ``ua-train-ppo``, ``ua-reproduce``,
``ua-leaderboard``, ``ua-replay``) calls :func:`prepare_output_dir` (or
:func:`check_writable_file` for a single file) before it runs anything, so that a
read-only ``--out``, an ``--out`` below a file or a results file that is a directory is a
one-line :class:`OutputError` at once, not a traceback after the whole job.

The commands that run for long in one folder also :func:`lock_output_dir` it: an
exclusive ``fcntl.flock`` on ``<out>/.lock``, held until the process ends (the kernel
releases it when the process dies, however it dies), so that a second run on the same
folder stops at once with a message naming the first one's pid instead of doing every job
twice. Once the lock is held, :func:`remove_stale_temps` removes the temporary files that
killed writers of :mod:`ua_env.io.atomic` left behind.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

__all__ = [
    "OutputError",
    "check_writable_file",
    "lock_output_dir",
    "prepare_output_dir",
    "release_output_dir",
    "remove_stale_temps",
]

LOCK_NAME = ".lock"
_held: dict[Path, int] = {}  # folder -> the open lock file's descriptor, for the process


class OutputError(OSError):
    """An output folder or file that cannot be written or is held by another run."""


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def prepare_output_dir(path: str | Path, *, label: str = "--out") -> Path:
    """Make the folder ``path`` (and its parents) and prove it writable by writing and
    removing a probe file in it. Raises :class:`OutputError` naming ``label`` and why."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{label} {str(path)!r} exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise OutputError(f"{label} {str(path)!r} cannot be written: {_reason(exc)}") from None
    return path


def check_writable_file(path: str | Path, *, label: str) -> Path:
    """Check that the file ``path`` can be (re)written atomically: not a directory, and its
    folder writable (made if missing). Raises :class:`OutputError`."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{label} {str(path)!r} is a directory, not a file")
    prepare_output_dir(path.parent, label=f"{label}'s folder")
    if path.exists() and not os.access(path, os.R_OK):
        raise OutputError(f"{label} {str(path)!r} cannot be read")
    return path


def lock_output_dir(path: str | Path, *, label: str = "--out") -> Path:
    """Hold ``<path>/.lock`` for the rest of the process (again: a no-op).

    Raises :class:`OutputError` naming the pid written in the lock file if another
    process holds it.
    """
    path = Path(path).resolve()
    if path in _held:
        return path / LOCK_NAME
    lock = path / LOCK_NAME
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as exc:
        raise OutputError(
            f"{label} {str(path)!r}: cannot open {LOCK_NAME}: {_reason(exc)}"
        ) from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        other = os.read(fd, 32).decode("ascii", "replace").strip() or "unknown"
        os.close(fd)
        raise OutputError(
            f"{label} {str(path)!r} is in use by another run (pid {other}); wait for it to "
            "end or choose another folder"
        ) from None
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    _held[path] = fd
    return lock


def release_output_dir(path: str | Path) -> None:
    """Let go of a lock taken by :func:`lock_output_dir` before the process ends."""
    fd = _held.pop(Path(path).resolve(), None)
    if fd is not None:
        os.close(fd)


def remove_stale_temps(path: str | Path, names: Iterable[str]) -> list[Path]:
    """Remove ``.<name>.*.tmp`` in the folder ``path`` for each of ``names``: the
    temporary files of :func:`ua_env.io.atomic.atomic_write` that a killed writer left.
    Call it only while holding the folder's lock. Returns what was removed."""
    removed = []
    folder = Path(path)
    for name in names:
        for stale in folder.glob(f".{name}.*.tmp"):
            if stale.is_file() and not stale.is_symlink():
                stale.unlink(missing_ok=True)
                removed.append(stale)
    return removed
