"""How the parallel kernels use threads, so that they hold up on a busy machine.

The batch engine and the vector engine run a ``prange`` over rollouts on numba's threads.
One vector-env step is about a millisecond of work, so the way threads wait and share work
decides the speed as much as the work does. Four rules (their measurements are in
docs/performance.md, "Threads under load"):

Spinning waits, with the adaptive choice below
    numba's OpenMP layer (GNU libgomp) lets an idle thread spin for a few milliseconds
    before it sleeps: a spinning thread starts the next step at once, a sleeping one must
    be woken, which on a one-millisecond step costs what a second thread gains. When
    another process holds a core, spinning makes a parallel region wait for a thread that
    lost its core; the adaptive choice then runs the call site on one thread. So ua-env
    keeps libgomp's default; ``OMP_WAIT_POLICY=PASSIVE`` (or ``GOMP_SPINCOUNT``) in the
    environment, before ua-env is imported, changes it.

Work shared dynamically
    The rows of a call are cut into :func:`chunk_count` strided chunks, handed out one at a
    time (``numba.parallel_chunksize(1)``) instead of in equal static shares: a thread that
    lost its core does fewer chunks instead of holding up the others, and rows that end
    early (a collision) balance out.

Serial below a threshold
    A call with fewer than :data:`SERIAL_BELOW_ROWS` rows runs on the calling thread alone:
    waking a second thread costs more than it saves (a model-predictive controller asks
    for a handful of rows at a time).

Serial or parallel, whichever is faster here and now
    Between those, a call of about a millisecond (a vector-env step) may run faster on one
    thread than on all of them: on a machine whose other cores are busy, the region waits
    for a thread that has no core, and waking threads costs as much as the work. No fixed
    threshold is right on every machine and at every load, so each call site measures:
    :class:`ThreadChoice` times the calls of a site (per row, one record per power-of-two
    row count), uses the faster of serial and parallel by the median of each mode's last
    :data:`RECENT_CALLS` calls (so that one call held up by the operating system does not
    switch the mode), and tries the other again now and then (after 8 calls, then 16, 32,
    ... up to 256 while it keeps losing), so it follows the load as it comes and goes.
    Calls longer than :data:`ALWAYS_PARALLEL_SECONDS` always run in parallel: there the
    threads' overhead is small, and a serial trial would cost a whole call.
    ``UA_ENV_THREADS=parallel`` or ``serial`` in the environment (or :func:`set_thread_mode`)
    fixes the choice instead.

Chunking and the thread count decide only which thread plays which row: every row has its
own workspace, so results are the same to the bit whatever the threads do.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import statistics
import time
from collections import deque
from collections.abc import Iterator

import numba

__all__ = [
    "ALWAYS_PARALLEL_SECONDS",
    "RECENT_CALLS",
    "SERIAL_BELOW_ROWS",
    "THREAD_MODES",
    "ThreadChoice",
    "chunk_count",
    "parallel_rows",
    "set_thread_mode",
    "thread_mode",
]

#: Calls with fewer rows than this run on one thread.
SERIAL_BELOW_ROWS = 8
#: Chunks per thread: enough for a thread that lost its core to hand work to the others.
CHUNKS_PER_THREAD = 8
#: A call site whose parallel calls take longer than this [s] is not tried serially.
ALWAYS_PARALLEL_SECONDS = 0.05
#: ``"adaptive"`` (the default), ``"parallel"`` (all threads from SERIAL_BELOW_ROWS rows
#: on) or ``"serial"`` (always one thread).
THREAD_MODES = ("adaptive", "parallel", "serial")

# Trials of the losing mode: after FIRST_TRIAL calls, the gap doubling up to LAST_TRIAL.
FIRST_TRIAL = 8
LAST_TRIAL = 256
#: A mode's speed is the median seconds per row of its last this many calls.
RECENT_CALLS = 5


def _checked_mode(mode: str, what: str) -> str:
    if mode not in THREAD_MODES:
        raise ValueError(f"{what} must be one of {', '.join(THREAD_MODES)}, got {mode!r}")
    return mode


_mode = _checked_mode(
    os.environ.get("UA_ENV_THREADS", "adaptive").strip().lower() or "adaptive", "UA_ENV_THREADS"
)


def thread_mode() -> str:
    """The mode in force: ``"adaptive"``, ``"parallel"`` or ``"serial"`` (see above)."""
    return _mode


def set_thread_mode(mode: str) -> str:
    """Set the mode for every call site from now on; returns the previous one.

    Forgets what the adaptive mode had measured, so a benchmark can compare the modes in one
    process: ``previous = set_thread_mode("parallel"); ...; set_thread_mode(previous)``.
    """
    global _mode
    previous, _mode = _mode, _checked_mode(mode, "thread mode")
    _choices.clear()
    return previous


@dataclasses.dataclass
class ThreadChoice:
    """What one call site (at one size of call) has measured: serial against parallel.

    ``recent[threads]`` holds the wall time per row of the last :data:`RECENT_CALLS` calls
    run on ``threads`` threads, and :meth:`seconds_per_row` their median (None until one
    ran). :meth:`threads_for_next_call` picks the faster, except that every ``gap`` calls
    it tries the other; :meth:`record` takes the time of a call.
    """

    parallel_threads: int
    recent: dict[int, deque] = dataclasses.field(default_factory=dict)
    calls_to_trial: int = 0
    gap: int = FIRST_TRIAL
    warmed_up: bool = False
    # The medians and the faster mode, updated by record(): every call of the site reads
    # them, and a call is a millisecond, so they are not recomputed per call.
    _median: dict[int, float | None] = dataclasses.field(default_factory=dict, init=False)
    _faster: int = dataclasses.field(default=0, init=False)

    def __post_init__(self) -> None:
        self.recent = {t: deque(maxlen=RECENT_CALLS) for t in (1, self.parallel_threads)}
        self._median = dict.fromkeys(self.recent)
        self._faster = self.parallel_threads

    def seconds_per_row(self, threads: int) -> float | None:
        """The median seconds per row of the recent calls on ``threads`` threads."""
        return self._median[threads]

    def threads_for_next_call(self) -> int:
        """Threads for the next call: the faster mode, or the slower one when a trial is due."""
        if self._median[self.parallel_threads] is None:
            return self.parallel_threads
        if self._median[1] is None:
            return 1
        if self.calls_to_trial > 0:
            self.calls_to_trial -= 1
            return self._faster
        self.calls_to_trial = self.gap
        return 1 if self._faster != 1 else self.parallel_threads

    def record(self, threads: int, rows: int, seconds: float) -> None:
        """Take the wall time of a call of ``rows`` rows that ran on ``threads`` threads."""
        if not self.warmed_up:
            # The first call may have loaded or compiled the kernel: not a measurement.
            self.warmed_up = True
            return
        before = self._faster
        self.recent[threads].append(seconds / rows)
        self._median[threads] = statistics.median(self.recent[threads])
        serial, parallel = self._median[1], self._median[self.parallel_threads]
        serial_wins = serial is not None and parallel is not None and serial < parallel
        self._faster = 1 if serial_wins else self.parallel_threads
        # A trial that changed nothing waits twice as long next time; a change starts over.
        if self._faster != before:
            self.gap = FIRST_TRIAL
        elif threads != before:
            self.gap = min(2 * self.gap, LAST_TRIAL)


_choices: dict[tuple[str, int, int], ThreadChoice] = {}


def chunk_count(rows: int, threads: int | None = None) -> int:
    """How many strided chunks the parallel loop over ``rows`` rows uses on ``threads``
    threads (default: numba's current count); at least 1."""
    threads = numba.get_num_threads() if threads is None else threads
    return max(1, min(rows, CHUNKS_PER_THREAD * threads))


def _choice(site: str, rows: int, threads: int) -> ThreadChoice:
    key = (site, rows.bit_length(), threads)
    choice = _choices.get(key)
    if choice is None:
        choice = _choices[key] = ThreadChoice(threads)
    return choice


@contextlib.contextmanager
def parallel_rows(rows: int, site: str = "kernel") -> Iterator[int]:
    """Run the parallel kernel called inside under the policy above; yields the chunk count.

    ``site`` names the call site (``"vector-step"``, ``"simulate"``, ...): the adaptive
    mode keeps its measurements per site and per power-of-two row count.

    >>> with parallel_rows(len(states), "advance") as chunks:            # doctest: +SKIP
    ...     _advance_rows(model, states, ..., chunks, ...)
    """
    threads = numba.get_num_threads()
    choice = None
    if threads == 1 or _mode == "serial" or rows < SERIAL_BELOW_ROWS:
        use = 1
    elif _mode == "parallel":
        use = threads
    else:
        choice = _choice(site, rows, threads)
        parallel_time = choice.seconds_per_row(threads)
        if parallel_time is not None and parallel_time * rows > ALWAYS_PARALLEL_SECONDS:
            choice, use = None, threads
        else:
            use = choice.threads_for_next_call()
    if use != threads:
        numba.set_num_threads(use)
    # numba.set_parallel_chunksize rather than its context manager: one call fewer, and
    # this wraps every millisecond-long vector step.
    previous_chunksize = numba.set_parallel_chunksize(1)
    began = time.perf_counter()
    try:
        yield chunk_count(rows, use)
    finally:
        numba.set_parallel_chunksize(previous_chunksize)
        if use != threads:
            numba.set_num_threads(threads)
    if choice is not None:
        choice.record(use, rows, time.perf_counter() - began)
