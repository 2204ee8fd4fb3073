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

Nothing a run finished is lost to the next command:

* a folder that holds a finished run (its :data:`RUN_DONE` file, ``result.json``, which
  the training commands write last) is refused by :func:`refuse_finished_run` unless the
  command was given ``--resume`` (continue it) or ``--force`` (replace it);
* a single output file is refused by :func:`check_not_an_input` if it is one of the
  command's own inputs (the same file by inode: a hard link or a second path counts), and
  by :func:`check_replaceable` if it exists and is not a file of the kind the command
  writes (``ua-replay --out`` at a checkpoint, ``--export-ompl-db`` at ``leaderboard.md``);
* the ``.lock`` is opened without following a link (:mod:`ua_env.io.owned`), and an output
  folder that is itself a symbolic link is refused unless the user named it (``--out``): a
  folder the command names by its own rule (``runs/ga-paper-seed0``) is ours to make, and
  a link there is not ours.
"""

from __future__ import annotations

import fcntl
import os
import stat
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import IO

from ua_env.io.owned import OutputError, file_kind, open_owned, refuse_link

__all__ = [
    "LOCK_NAME",
    "RUN_DONE",
    "OutputError",
    "check_new_file",
    "check_not_an_input",
    "check_output_file",
    "check_replaceable",
    "check_writable_file",
    "lock_output_dir",
    "prepare_output_dir",
    "refuse_finished_run",
    "release_output_dir",
    "remove_stale_temps",
]

LOCK_NAME = ".lock"
#: The file whose presence marks a finished run: ``ua-train-ga`` and ``ua-train-ppo`` write
#: it last, after every other file of the run.
RUN_DONE = "result.json"
_held: dict[Path, IO[bytes]] = {}  # folder -> its open lock file, for the process


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def prepare_output_dir(path: str | Path, *, label: str = "--out", named: bool = True) -> Path:
    """Make the folder ``path`` (and its parents) and prove it writable by writing and
    removing a probe file in it. Raises :class:`OutputError` naming ``label`` and why.

    ``named=False`` says the command chose the folder itself (a default built from a
    scenario's name): then ``path`` must not be a symbolic link. A folder the user named
    may be one (``--out runs/latest``).
    """
    path = Path(path)
    if not named and path.is_symlink():
        raise OutputError(
            f"{label} {str(path)!r} (the default output folder) is a symbolic link, which "
            "ua-env did not make: remove it, or name the folder with --out"
        )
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
    """Check that the file ``path`` can be (re)written or appended to: not a symbolic link,
    a directory or any other file that is not regular (a FIFO would block its writer), and
    its folder writable (made if missing). Raises :class:`OutputError`."""
    path = refuse_link(path, label=label)
    if path.is_dir():
        raise OutputError(f"{label} {str(path)!r} is a directory, not a file")
    if path.exists() and not path.is_file():
        kind = file_kind(path.stat().st_mode)
        raise OutputError(f"{label} {str(path)!r} is {kind}, not a regular file")
    prepare_output_dir(path.parent, label=f"{label}'s folder")
    if path.exists() and not os.access(path, os.R_OK):
        raise OutputError(f"{label} {str(path)!r} cannot be read")
    return path


def check_new_file(path: str | Path, *, label: str, force: bool = False) -> Path:
    """:func:`check_writable_file`, and refuse a file that exists already unless ``force``
    (the command would replace what an earlier run wrote). Raises :class:`OutputError`."""
    path = check_writable_file(path, label=label)
    if path.exists() and not force:
        raise OutputError(f"{label} {str(path)!r} exists; pass --force to replace it")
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
    handle = open_owned(lock, "r+b", label=f"{label}'s lock file")  # never through a link
    fd = handle.fileno()
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        other = os.read(fd, 32).decode("ascii", "replace").strip() or "unknown"
        handle.close()
        raise OutputError(
            f"{label} {str(path)!r} is in use by another run (pid {other}); wait for it to "
            "end or choose another folder"
        ) from None
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    _held[path] = handle
    return lock


def release_output_dir(path: str | Path) -> None:
    """Let go of a lock taken by :func:`lock_output_dir` before the process ends."""
    handle = _held.pop(Path(path).resolve(), None)
    if handle is not None:
        handle.close()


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


def refuse_finished_run(
    path: str | Path,
    *,
    resume: bool = False,
    force: bool = False,
    label: str = "--out",
    done: str = RUN_DONE,
) -> None:
    """Refuse to start a fresh run in a folder that holds a finished one.

    Call it on the output folder before any work. A folder holds a finished run if its
    ``done`` file exists (default :data:`RUN_DONE`; a command whose runs end with another
    file names it: the seed selection's ``summary.json``; a link or a directory of that
    name counts: it is not ours to replace). With ``resume`` (continue the run) or
    ``force`` (replace it) nothing is refused. Raises :class:`OutputError`: ``--out
    'runs/x' holds a finished run (result.json): pass --resume to continue it or --force
    to replace it``.
    """
    if resume or force or not os.path.lexists(Path(path) / done):
        return
    raise OutputError(
        f"{label} {str(path)!r} holds a finished run ({done}): pass --resume to "
        "continue it or --force to replace it, or choose another folder"
    )


def check_not_an_input(
    path: str | Path, inputs: Iterable[str | Path | None], *, label: str
) -> Path:
    """Refuse an output file ``path`` that is one of the command's ``inputs`` (``None``
    entries are skipped): the same file by device and inode (:func:`os.path.samefile`), so
    a second path, a ``..`` or a hard link to the input is caught too. Raises
    :class:`OutputError` naming both."""
    path = Path(path)
    for source in inputs:
        if source is None:
            continue
        try:
            same = os.path.samefile(path, source)
        except OSError:  # one of them does not exist (yet): they cannot be one file
            continue
        if same:
            raise OutputError(
                f"{label} {str(path)!r} is the input file {str(source)!r}; writing it would "
                "destroy it: choose another file"
            )
    return path


def check_replaceable(
    path: str | Path, *, magic: bytes, kind: str, label: str, force: bool = False
) -> Path:
    """Refuse to replace an existing file at ``path`` that is not of the ``kind`` the
    command writes, as told by its first bytes (``magic``: ``b"GIF8"`` for a GIF,
    ``b"SQLite format 3\\0"`` for an SQLite database); an empty file is replaceable.

    This keeps an output pointed by mistake at a run's checkpoint, its ``results.jsonl``
    or its ``leaderboard.md`` from overwriting it. ``force`` replaces anyway. Raises
    :class:`OutputError` naming the file and what it is.
    """
    path = Path(path)
    try:
        info = os.stat(path)
    except OSError:  # missing (or unreachable: check_writable_file says why)
        return path
    if not stat.S_ISREG(info.st_mode):
        raise OutputError(f"{label} {str(path)!r} is {file_kind(info.st_mode)}, not a file")
    if force or info.st_size == 0:
        return path
    try:
        with open(path, "rb") as handle:
            head = handle.read(len(magic))
    except OSError as exc:
        raise OutputError(f"{label} {str(path)!r} cannot be read: {_reason(exc)}") from None
    if head != magic:
        raise OutputError(
            f"{label} {str(path)!r} exists and is not {kind}; it is not replaced: remove it "
            "or choose another file"
        )
    return path


def check_output_file(
    path: str | Path,
    *,
    inputs: Iterable[str | Path | None] = (),
    magic: bytes,
    kind: str,
    label: str,
    force: bool = False,
) -> Path:
    """The checks of a command's single output file, before any work, in one call:
    writable and not a link (:func:`check_writable_file`), not one of ``inputs``
    (:func:`check_not_an_input`) and, if it exists, a file of the ``kind`` the command
    writes (:func:`check_replaceable`). Raises :class:`OutputError`."""
    check_writable_file(path, label=label)
    check_not_an_input(path, inputs, label=label)
    return check_replaceable(path, magic=magic, kind=kind, label=label, force=force)
