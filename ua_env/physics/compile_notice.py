"""One line on stderr when this process starts compiling ua-env's kernels.

numba compiles a kernel on its first call unless its disk cache (:mod:`ua_env.physics.jit`)
already holds it: the first ``simulate``, ``env.step`` or ``make_vec`` after an install or
an edit of the kernel sources then waits minutes with nothing printed. A listener on
numba's ``numba:compile`` event, which fires only on a cache miss, prints once per process::

    ua-env: compiling numba kernels on first use (up to 2 minutes a kernel family on a
    2-core machine, once per version; `python -m ua_env.warmup` compiles them ahead, with a
    line per family)

``ua_env`` installs it on import (:func:`install`); :mod:`ua_env.warmup`, which announces its
own work, silences it with :func:`silenced`. Nothing is printed when the cache is warm.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator

from numba.core import event

__all__ = ["EXPECTED", "NOTICE", "install", "silenced"]

#: How long a cold compile takes, as every notice says it (docs/performance.md, "Compile
#: time": 73 and 93 CPU seconds for the first ``simulate`` and the first ``env.step``).
EXPECTED = "up to 2 minutes a kernel family on a 2-core machine"

NOTICE = (
    f"ua-env: compiling numba kernels on first use ({EXPECTED}, once per version; "
    "`python -m ua_env.warmup` compiles them ahead, with a line per family)"
)


class _Notice(event.Listener):
    """Prints :data:`NOTICE` at the first compilation of a ua-env function, then never."""

    def __init__(self) -> None:
        self.told = False
        self.silent = 0

    def on_start(self, ev: event.Event) -> None:
        if self.told or self.silent:
            return
        function = (ev.data or {}).get("dispatcher")
        module = getattr(getattr(function, "py_func", None), "__module__", "") or ""
        if module.split(".")[0] == "ua_env":
            self.told = True
            print(NOTICE, file=sys.stderr, flush=True)

    def on_end(self, ev: event.Event) -> None:
        pass


_LISTENER = _Notice()
_installed = False


def install() -> None:
    """Listen for compilations in this process (once; installing again does nothing)."""
    global _installed
    if not _installed:
        event.register("numba:compile", _LISTENER)
        _installed = True


@contextlib.contextmanager
def silenced() -> Iterator[None]:
    """No notice inside the block (for callers that announce compilation themselves)."""
    _LISTENER.silent += 1
    try:
        yield
    finally:
        _LISTENER.silent -= 1
