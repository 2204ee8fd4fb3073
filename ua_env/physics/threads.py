"""How the parallel kernels use threads, so that they hold up on a busy machine.

The batch engine and the vector engine run a ``prange`` over rollouts on numba's threads.
One vector-env step is about a millisecond of work, so the way threads wait and share work
decides the speed as much as the work does. Three rules (measured in docs/performance.md,
``python benchmarks/bench_batch.py --background-load``):

Passive waiting
    numba's OpenMP layer (GNU libgomp) lets idle threads spin for a long time before they
    sleep. When another process holds a core, the spinning thread and the working thread
    fight for it, and the whole parallel region waits for the loser: a 64-env vector step
    fell from ~80,000 to ~9,000 steps/s with one busy core beside it. So, unless the user
    has chosen otherwise, ``OMP_WAIT_POLICY`` is set to ``PASSIVE`` here, before numba loads
    its thread pool (libgomp reads it once, when it is loaded). ``OMP_WAIT_POLICY=ACTIVE``
    in the environment restores spinning.

Work shared dynamically
    The rows of a call are cut into :func:`chunk_count` strided chunks, handed out one at a
    time (``numba.parallel_chunksize(1)``) instead of in equal static shares: a thread that
    lost its core does fewer chunks instead of holding up the others, and rows that end
    early (a collision) balance out.

Serial below a threshold
    A call with fewer than :data:`SERIAL_BELOW_ROWS` rows runs on the calling thread alone:
    waking a second thread costs more than it saves (a model-predictive controller asks
    for a handful of rows at a time).

Chunking decides only which thread plays which row: every row has its own workspace, so
results are the same to the bit whatever the threads do.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

import numba

__all__ = ["SERIAL_BELOW_ROWS", "chunk_count", "parallel_rows"]

# Must run before numba's thread pool (and with it libgomp) is loaded: ua_env.physics.jit
# imports this module, and nothing in ua-env launches a parallel kernel before that.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

#: Calls with fewer rows than this run on one thread.
SERIAL_BELOW_ROWS = 8
#: Chunks per thread: enough for a thread that lost its core to hand work to the others.
CHUNKS_PER_THREAD = 8


def chunk_count(rows: int) -> int:
    """How many strided chunks the parallel loop over ``rows`` rows uses (at least 1)."""
    return max(1, min(rows, CHUNKS_PER_THREAD * numba.get_num_threads()))


@contextlib.contextmanager
def parallel_rows(rows: int) -> Iterator[int]:
    """Run the parallel kernel called inside under the policy above; yields the chunk count.

    >>> with parallel_rows(len(states)) as chunks:            # doctest: +SKIP
    ...     _advance_rows(model, states, ..., chunks, ...)
    """
    threads = numba.get_num_threads()
    serial = rows < SERIAL_BELOW_ROWS and threads > 1
    if serial:
        numba.set_num_threads(1)
    try:
        with numba.parallel_chunksize(1):
            yield chunk_count(rows)
    finally:
        if serial:
            numba.set_num_threads(threads)
