"""Write a file so that a reader sees either the old content or the whole new one.

Every file ua-env and its commands write (results, checkpoints, reports, figures, saved
scenarios) goes through :func:`atomic_write` or :func:`atomic_write_text`:

1. the content goes to a temporary file with a unique name *in the target's folder* (a
   rename across file systems would not be atomic), created with the mode a plain ``open``
   would give under the process's umask (``tempfile`` alone would give 0600);
2. it is flushed and ``fsync``-ed, then renamed over the target (``os.replace``), so a kill
   or a power cut at any moment leaves the old file or the new one, never half of one;
3. if anything fails on the way, the temporary file is removed and the error propagates.

A target that is a symbolic link is refused (:func:`ua_env.io.owned.refuse_link`), before
anything is written: the rename would replace the link, not write where it points, and a
link in an output folder is not one ua-env made.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO

from ua_env.io.owned import refuse_link

__all__ = ["atomic_write", "atomic_write_bytes", "atomic_write_text"]


def _umask() -> int:
    # os.umask can only be read by setting it; set it back at once.
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write(path: str | Path, write: Callable[[IO[bytes]], None]) -> Path:
    """Write ``path`` atomically: ``write(handle)`` fills a binary handle to a temporary file.

    Returns the target path. The target's folder must exist. Raises
    :class:`~ua_env.io.owned.OutputError` if the target is a symbolic link.
    """
    path = refuse_link(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    tmp = Path(tmp_name)
    try:
        os.chmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`)."""
    return atomic_write(path, lambda handle: handle.write(data))


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` as UTF-8 to ``path`` atomically (see :func:`atomic_write`)."""
    return atomic_write_bytes(path, text.encode("utf-8"))
