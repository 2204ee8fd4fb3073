"""How a long task shows its progress on stderr: a bar on a terminal, a plain line every few
seconds in a log file, or nothing.

The ``ua-*`` commands that can run for a minute or more (``ua-train-ga``, ``ua-train-ppo``,
``ua-leaderboard``, ``ua-replay``) take ``--progress MODE``, read by
:meth:`ProgressMode.parse`:

``auto`` (the default)
    ``bar`` when stderr is a terminal, else ``lines``: a run whose stderr goes to a log
    file or a pipe still says that it is alive.
``bar``
    a tqdm bar on stderr, also off a terminal (``lines`` if tqdm is not installed).
``lines`` or ``lines:SECONDS``
    one plain line on stderr every SECONDS (default 10), such as
    ``GA: 120/300 gen (40%), 3.1 s, about 4.6 s left, best=6.68e+06``, and a last one
    when the task ends (only if it ran long enough to print one before).
``none``
    nothing.

A :class:`Progress` is one task in one of these modes. Its lines come from a timer
thread, not from the task's updates, so a task that reports no counts (the leaderboard's
report, the writing of a GIF) or a long step between two updates still prints on time.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from dataclasses import dataclass
from typing import IO

__all__ = ["DEFAULT_INTERVAL", "MODES", "Progress", "ProgressMode"]

#: Seconds between two lines of the ``lines`` mode.
DEFAULT_INTERVAL = 10.0
#: The modes of ``--progress`` (``lines`` also as ``lines:SECONDS``).
MODES = ("auto", "bar", "lines", "none")


@dataclass(frozen=True)
class ProgressMode:
    """One of :data:`MODES`, and the seconds between two lines of the ``lines`` mode."""

    kind: str = "auto"
    interval: float = DEFAULT_INTERVAL

    def __post_init__(self) -> None:
        if self.kind not in MODES:
            raise ValueError(f"progress must be one of {', '.join(MODES)}, got {self.kind!r}")
        if not (isinstance(self.interval, int | float) and math.isfinite(self.interval)
                and self.interval > 0):  # fmt: skip
            raise ValueError(f"progress interval must be a positive number, got {self.interval!r}")

    @classmethod
    def parse(cls, text: ProgressMode | str) -> ProgressMode:
        """``"auto"``, ``"bar"``, ``"lines"``, ``"lines:SECONDS"`` or ``"none"`` as a mode (a
        mode is returned as it is); anything else raises a one-line ``ValueError``."""
        if isinstance(text, ProgressMode):
            return text
        kind, colon, seconds = str(text).partition(":")
        if kind not in MODES:
            raise ValueError(
                f"expected one of auto, bar, lines, lines:SECONDS, none; got {str(text)!r}"
            )
        if not colon:
            return cls(kind)
        if kind != "lines":
            raise ValueError(f"only lines takes :SECONDS (lines:5), got {str(text)!r}")
        try:
            interval = float(seconds)
        except ValueError:
            interval = math.nan
        if not (math.isfinite(interval) and interval > 0):
            raise ValueError(f"lines:SECONDS needs a positive number of seconds, got {text!r}")
        return cls("lines", interval)

    def shown_as(self, stream: IO[str]) -> str:
        """What this mode shows on ``stream``: ``"bar"``, ``"lines"`` or ``"none"``."""
        if self.kind != "auto":
            return self.kind
        isatty = getattr(stream, "isatty", None)
        return "bar" if isatty is not None and isatty() else "lines"


class Progress:
    """One task's progress on stderr, in a :class:`ProgressMode`; a context manager.

    >>> with Progress("lines:5", "GA", total=300, unit="gen") as progress:   # doctest: +SKIP
    ...     for gen in range(1, 301):
    ...         progress.update(gen, best=f"{best:.4g}")

    Args:
        mode: a :class:`ProgressMode` or its text (:meth:`ProgressMode.parse`).
        desc: the task's name, the start of every line.
        total: the count at which the task is done (None: no count, only the time).
        unit: what is counted (``"gen"``, ``"step"``, ``"job"``, ``"frame"``).
        initial: the count at the start (a resumed run's).
        stream: where to write (default ``sys.stderr`` at the time of the call).
    """

    def __init__(
        self,
        mode: ProgressMode | str,
        desc: str,
        *,
        total: int | None = None,
        unit: str = "it",
        initial: int = 0,
        stream: IO[str] | None = None,
    ):
        self.mode = ProgressMode.parse(mode)
        self.desc, self.total, self.unit = desc, total, unit
        self.initial = self.n = int(initial)
        self.note: dict[str, object] = {}
        self._stream = sys.stderr if stream is None else stream
        self.shown_as = self.mode.shown_as(self._stream)
        self._start = time.monotonic()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._lines_printed = 0
        self._bar = None
        self._thread: threading.Thread | None = None
        if self.shown_as == "bar":
            try:
                from tqdm.auto import tqdm
            except ImportError:  # the bar is an extra's; a log line says the same
                self.shown_as = "lines"
            else:
                self._bar = tqdm(total=total, initial=initial, desc=desc, unit=unit,
                                 mininterval=0.5, file=self._stream)  # fmt: skip
        if self.shown_as == "lines":
            self._thread = threading.Thread(target=self._tick, name=f"progress {desc}", daemon=True)
            self._thread.start()

    def update(self, n: int | None = None, **note: object) -> None:
        """The count so far (absolute, not an increment; None keeps it) and notes shown
        after it (``best=...``); cheap enough to call at every step."""
        with self._lock:
            if n is not None:
                self.n = int(n)
            self.note.update(note)
        if self._bar is not None:
            if n is not None:
                self._bar.update(self.n - self._bar.n)  # tqdm redraws at most every 0.5 s
            if note:
                self._bar.set_postfix({k: str(v) for k, v in self.note.items()}, refresh=False)

    def write(self, message: str) -> None:
        """Print ``message`` on a line of its own on the stream, under the bar if there is
        one (so that the bar stays whole)."""
        if self._bar is not None:
            self._bar.write(message, file=self._stream)
        else:
            self._print(message)

    def line(self, *, done: bool = False) -> str:
        """The task's state as one line: ``desc: n/total unit (p%), t s[, about s left]``
        and the notes; ``done in t s`` at the end."""
        with self._lock:
            n, note = self.n, dict(self.note)
        elapsed = time.monotonic() - self._start
        parts = []
        if self.total:
            parts.append(f"{n:,}/{self.total:,} {self.unit} ({100 * n / self.total:.0f}%)")
        elif n > self.initial or self.total is not None:
            parts.append(f"{n:,} {self.unit}")
        if done:
            parts.append(f"done in {elapsed:.1f} s")
        else:
            parts.append(f"{elapsed:.1f} s")
            if self.total and self.initial < n < self.total:
                left = (self.total - n) * elapsed / (n - self.initial)
                parts.append(f"about {left:.{1 if left < 10 else 0}f} s left")
        parts += [f"{key}={value}" for key, value in note.items()]
        return f"{self.desc}: " + ", ".join(parts)

    def close(self, *, done: bool = True) -> None:
        """End the task: stop the lines (with a last one, if the task printed any and
        ``done``) or close the bar. Closing twice does nothing."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            self._thread = None
            if done and self._lines_printed:
                self._print(self.line(done=True))
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(done=exc_type is None)

    def _tick(self) -> None:
        while not self._stop.wait(self.mode.interval):
            self._print(self.line())
            self._lines_printed += 1

    def _print(self, message: str) -> None:
        # One write per line: the timer thread and the task's own messages never mix
        # within a line.
        self._stream.write(message + "\n")
        self._stream.flush()
