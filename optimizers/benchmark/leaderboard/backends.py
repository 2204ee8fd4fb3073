"""Where the jobs run: a local process pool, or a Ray cluster."""

from __future__ import annotations

import ctypes
import logging
import multiprocessing
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from optimizers.benchmark.leaderboard.jobs import Job, worker_run_job

RAY_MISSING = 'the Ray backend needs Ray: pip install "ua-env[distributed]"'
#: Seconds to wait for a Ray cluster's address to answer before giving up.
RAY_CONNECT_TIMEOUT_S = 10.0
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


OnRow = Callable[[Job, dict[str, Any]], None]
OnError = Callable[[Job, BaseException], None]


def run_local(jobs: Sequence[Job], workers: int, on_row: OnRow, on_error: OnError) -> None:
    """Run ``jobs`` in a pool of ``workers`` spawned processes; report each as it finishes.

    ``spawn``, not ``fork``: a forked child inherits numba's thread pool in whatever state
    the parent's threads left it, which can deadlock.

    A worker never outlives the leaderboard: it asks the kernel for SIGKILL when its parent
    dies (``PR_SET_PDEATHSIG`` on Linux) and watches its parent pid besides
    (:func:`_watch_parent`); an interrupted run (Ctrl-C, SIGTERM) kills the running workers
    before it returns.
    """
    if not jobs:
        return
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(jobs)),
        mp_context=context,
        initializer=_watch_parent,
        initargs=(os.getpid(),),
    )
    try:
        futures = {pool.submit(worker_run_job, job): job for job in jobs}
        for future in as_completed(futures):
            job = futures[future]
            try:
                row = future.result()
            except Exception as exc:  # the job's own error, or a dead worker
                on_error(job, exc)
            else:
                on_row(job, row)
    except BaseException:
        processes = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:  # running jobs would go on to their end otherwise
            process.kill()
        for process in processes:
            process.join(timeout=5)
        raise
    pool.shutdown(wait=True)


def _watch_parent(parent: int) -> None:
    """A pool worker's initializer: die with the leaderboard, however it ends.

    On Linux the kernel sends SIGKILL when the parent dies (``prctl(PR_SET_PDEATHSIG)``);
    everywhere a daemon thread checks once a second that the parent is still the one that
    started the worker, and ends the worker if not (a SIGKILLed parent's orphans are
    re-parented). The workers ignore SIGINT: a Ctrl-C goes to the whole process group,
    and the parent is the one that decides what to stop.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass  # the watchdog below still ends the worker
    if os.getppid() != parent:  # the parent died before the prctl
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="ua-parent-watchdog", daemon=True).start()


class BackendError(RuntimeError):
    """The backend could not start: Ray missing, or no cluster at the address."""


def _import_ray():
    try:
        import ray
    except ImportError:
        raise BackendError(RAY_MISSING) from None
    return ray


def run_ray(
    jobs: Sequence[Job],
    workers: int,
    on_row: OnRow,
    on_error: OnError,
    *,
    address: str | None = None,
) -> None:
    """Run ``jobs`` as Ray tasks; report each as it finishes.

    Without ``address`` a local cluster of ``workers`` CPUs is started (and stopped at the
    end). Its workers get the driver's ``PYTHONPATH``, so solvers that a package on that
    path registers through the ``ua_env.solvers`` entry points load in them too. A task
    whose worker dies (killed, out of memory) is retried up to 3 times by Ray; an exception
    raised by the job itself is not retried: it would only fail again.
    """
    if not jobs:
        return
    ray = _import_ray()
    if address:
        _check_reachable(address)
    try:
        if address:
            ray.init(address=address, logging_level=logging.WARNING)
        else:
            # address="local": a fresh cluster even if another one runs on this machine.
            ray.init(
                address="local",
                num_cpus=workers,
                include_dashboard=False,
                logging_level=logging.WARNING,
                runtime_env={"env_vars": {"PYTHONPATH": os.environ.get("PYTHONPATH", "")}},
            )
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise BackendError(f"could not start Ray ({address or 'local cluster'}): {exc}") from exc
    try:
        task = ray.remote(max_retries=3, retry_exceptions=False)(worker_run_job)
        pending = {task.remote(job): job for job in jobs}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                job = pending.pop(ref)
                try:
                    row = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    on_error(job, exc)
                else:
                    on_row(job, row)
    finally:
        ray.shutdown()


def _check_reachable(address: str, timeout: float = RAY_CONNECT_TIMEOUT_S) -> None:
    """Fail fast, with :class:`BackendError`, when nothing answers at a ``host:port`` (or
    ``ray://host:port``) address: ``ray.init`` would wait minutes there. Other forms
    (``auto``) are left to Ray."""
    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    if not sep or not port.isdigit():
        return
    try:
        socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout).close()
    except OSError as exc:
        reason = "timed out" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc))
        raise BackendError(
            f"no Ray cluster answers at {address} ({reason} within {timeout:g} s)"
        ) from None
