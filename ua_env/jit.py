"""The two numba decorators every compiled function in ua-env uses.

``kernel`` compiles a function on its own; ``inline_kernel`` also asks numba to inline it
into compiled callers, so the per-stage helpers of the RK4 loop cost no call.

Both switch off numba's reference counting (``_nrt=False``). The kernels allocate nothing
(every array comes in from a :class:`~ua_env.model.Workspace`), and with counting on, each
read of an array field of the :class:`~ua_env.model.Model` tuple paid an atomic increment and
decrement: measured here, a circle distance query took 82 ns with it and 7 ns without.
Both cache their machine code on disk (``cache=True``), so only the first process compiles.
"""

from __future__ import annotations

from functools import partial

from numba import njit

__all__ = ["inline_kernel", "kernel"]

kernel = partial(njit, cache=True, _nrt=False)
inline_kernel = partial(njit, cache=True, inline="always", _nrt=False)
