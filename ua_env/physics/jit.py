"""The numba decorators every compiled function in ua-env uses, and where their cache lives.

``kernel`` compiles a function on its own; ``inline_kernel`` also asks numba to inline it
into compiled callers, so the per-stage helpers of the RK4 loop cost no call;
``allocating_kernel`` and ``parallel_kernel`` serve the few functions around them that
allocate arrays or loop over rollouts in parallel.

numba inlines an ``inline_kernel`` by pasting its IR into every call site before typing,
which is most of a cold compile (docs/performance.md, "Compile time"). The small scalar
helpers (a clamp, the closest-point parameters) are inlined too: as plain ``kernel`` s,
left to LLVM, they saved 12 % of that compile but cost the batch engine 10-15 % of its
speed.

The first two switch off numba's reference counting (``_nrt=False``). The kernels allocate
nothing (every array comes in from a :class:`~ua_env.physics.model.Workspace`), and with counting
on, each read of an array field of the :class:`~ua_env.physics.model.Model` tuple paid an atomic
increment and decrement: measured here, a circle distance query took 82 ns with it and
7 ns without.

All of them cache their machine code on disk (``cache=True``), so only the first process
compiles. numba keys a function's cache on its own source file only, not on the files of
the functions it calls and inlines: after an edit to ``outcome.py`` the batch kernel in
``batch.py`` would go on running the old penalty. So the cache lives in a folder named by a
fingerprint of the *kernel sources* (``~/.cache/ua-env/numba-<hash>``, or under
``$XDG_CACHE_HOME``): this file and every module of the package that imports these
decorators. Compiled code reads module-level values (constants, other kernels) only from
such modules, which ``tests/test_kernel_cache.py`` checks for every compiled function, so an
edit that can change machine code starts a fresh cache, and an edit elsewhere (an env, a
scenario check, a figure) keeps the compiled kernels. A ``NUMBA_CACHE_DIR`` set by the user
wins.
"""

from __future__ import annotations

import hashlib
import os
import types
from functools import partial
from pathlib import Path

import numba
from numba import njit
from numba.extending import overload

__all__ = [
    "allocating_kernel",
    "compiled_twin",
    "inline_kernel",
    "kernel",
    "kernel_sources",
    "parallel_kernel",
    "variant_namespace",
]


#: How a module brings in these decorators: the mark of a kernel source.
_KERNEL_IMPORT = b"from ua_env.physics.jit import"


def kernel_sources() -> list[Path]:
    """The files whose text can change compiled code: this one, and every module of the
    package that imports these decorators (sorted)."""
    package = Path(__file__).parents[1]
    here = Path(__file__).resolve()
    return sorted(
        path
        for path in package.rglob("*.py")
        if path.resolve() == here or _KERNEL_IMPORT in path.read_bytes()
    )


def _source_fingerprint() -> str:
    digest = hashlib.sha1()
    package = Path(__file__).parents[1]
    for path in kernel_sources():
        digest.update(path.relative_to(package).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


if not os.environ.get("NUMBA_CACHE_DIR"):
    _base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    # numba reads this when each cached function is created, i.e. at decoration, which
    # happens after this module is imported.
    numba.config.CACHE_DIR = str(_base / "ua-env" / f"numba-{_source_fingerprint()}")

kernel = partial(njit, cache=True, _nrt=False)
inline_kernel = partial(njit, cache=True, inline="always", _nrt=False)
#: For the few compiled functions that allocate (workspaces, result arrays): counting on.
allocating_kernel = partial(njit, cache=True)
#: The batch loops: a ``prange`` over rollouts on all numba threads, without the GIL.
parallel_kernel = partial(njit, cache=True, parallel=True, nogil=True)
#: ``compiled_twin(f)`` decorates a function that returns, for numba's argument types, the
#: Python function compiled code runs in place of ``f`` (counting on): for a body numba
#: cannot compile as written, generated from data (``model_batch.row_model``).
compiled_twin = overload


def variant_namespace(module_globals: dict, functions: dict, suffix: str, **constants) -> dict:
    """The functions named in ``functions`` (name: its decorator, None for a plain
    function) compiled again from their own source, with the module's ``constants``
    replaced: a copy of ``module_globals`` with the constants and the new functions, in
    which they call each other's new version.

    numba prunes a branch on a module constant before it inlines anything, so each
    version compiles only its own side of such a branch. Each new function gets its own
    ``__qualname__`` (``<name>_<suffix>``), hence its own entries in the disk cache.
    """
    namespace = dict(module_globals, **constants)
    for name, decorator in functions.items():
        original = module_globals[name]
        source = getattr(original, "py_func", original)
        variant = types.FunctionType(source.__code__, namespace, source.__name__,
                                     source.__defaults__, source.__closure__)  # fmt: skip
        variant.__qualname__ = f"{source.__qualname__}_{suffix}"
        variant.__module__ = source.__module__
        variant.__doc__ = source.__doc__
        namespace[name] = variant if decorator is None else decorator(variant)
    return namespace
