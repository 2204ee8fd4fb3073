"""Files the project owns in an output folder (the ``.lock``, ``results.jsonl``, every
target of :mod:`ua_env.io.atomic`) are written only where they are, never through a
symbolic link the project did not make.

A link in an output folder is not ours: every file ua-env writes is a regular file, made by
``open`` or by an atomic rename. Following one would let whoever planted it choose what a
run truncates or appends to (``.lock -> ~/.bashrc``), and replacing one silently would
break a link the user made on purpose. So:

* :func:`open_owned` opens with ``O_NOFOLLOW`` (the kernel refuses a link as the last
  component, with no window between a check and the open) and ``O_NONBLOCK`` (a FIFO put in
  a file's place cannot block the open), then refuses anything but a regular file;
* :func:`refuse_link` is the check for a file that is replaced rather than opened
  (an atomic write's target): a link there is refused, not replaced.

Both raise :class:`OutputError` with one line naming the file and what it is. Links in the
folders *above* the file are the user's choice (``runs -> /scratch/runs``) and are
followed; whether the output folder itself may be a link is
:func:`ua_env.io.outdir.prepare_output_dir`'s rule.
"""

from __future__ import annotations

import errno
import fcntl
import os
import stat
from pathlib import Path
from typing import IO

__all__ = ["OutputError", "file_kind", "open_owned", "refuse_link"]


class OutputError(OSError):
    """An output folder or file that cannot be written, is held by another run, or must
    not be written (a link, a finished run, one of the run's own inputs)."""


_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISLNK, "a symbolic link"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
)


def file_kind(mode: int) -> str:
    """What an ``st_mode`` is, in words: ``"a FIFO (named pipe)"``, ``"a regular file"``."""
    for test, words in _KINDS:
        if test(mode):
            return words
    return "a regular file" if stat.S_ISREG(mode) else "not a regular file"


def _link_message(label: str, path: Path) -> str:
    return (
        f"{label} {str(path)!r} is a symbolic link; ua-env writes only files it made, never "
        "through a link: remove the link or choose another folder"
    )


def refuse_link(path: str | Path, *, label: str = "output file") -> Path:
    """Raise :class:`OutputError` if ``path`` is a symbolic link (dangling or not)."""
    path = Path(path)
    if path.is_symlink():
        raise OutputError(_link_message(label, path))
    return path


_MODES = {
    "r+b": os.O_RDWR | os.O_CREAT,  # read and write, made if missing (a lock file)
    "a+b": os.O_RDWR | os.O_CREAT | os.O_APPEND,  # append, and read the end (a log)
    "ab": os.O_WRONLY | os.O_CREAT | os.O_APPEND,
}


def open_owned(path: str | Path, mode: str = "a+b", *, label: str = "output file") -> IO[bytes]:
    """Open the project's file ``path`` in the binary ``mode`` (``"a+b"``, ``"ab"`` or
    ``"r+b"``; each makes the file if it is missing, with the umask's mode), never through
    a link and never blocking. Returns a binary file object.

    Raises :class:`OutputError` (one line naming ``label`` and the path) if ``path`` is a
    symbolic link or anything but a regular file, or cannot be opened.
    """
    path = Path(path)
    flags = _MODES[mode] | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
    try:
        fd = os.open(path, flags, 0o666)
    except OSError as exc:
        if exc.errno == errno.ELOOP:  # O_NOFOLLOW's answer to a link
            raise OutputError(_link_message(label, path)) from None
        if exc.errno == errno.ENXIO:  # O_WRONLY on a FIFO that no one reads
            raise OutputError(
                f"{label} {str(path)!r} is a FIFO (named pipe), not a regular file"
            ) from None
        reason = exc.strerror or type(exc).__name__
        raise OutputError(f"{label} {str(path)!r} cannot be opened: {reason}") from None
    try:
        mode_bits = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode_bits):
            raise OutputError(
                f"{label} {str(path)!r} is {file_kind(mode_bits)}, not a regular file"
            )
        # Blocking again for the writes: O_NONBLOCK was for the open alone.
        fcntl.fcntl(fd, fcntl.F_SETFL, fcntl.fcntl(fd, fcntl.F_GETFL) & ~os.O_NONBLOCK)
        return os.fdopen(fd, mode)
    except BaseException:
        os.close(fd)
        raise
