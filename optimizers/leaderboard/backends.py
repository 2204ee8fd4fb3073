"""Where the jobs run: a local process pool, or a Ray cluster."""

from __future__ import annotations

import logging
import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from optimizers.leaderboard.jobs import Job, worker_run_job

RAY_MISSING = 'the Ray backend needs Ray: pip install "ua-env[distributed]"'


OnRow = Callable[[Job, dict[str, Any]], None]
OnError = Callable[[Job, BaseException], None]


def run_local(jobs: Sequence[Job], workers: int, on_row: OnRow, on_error: OnError) -> None:
    """Run ``jobs`` in a pool of ``workers`` spawned processes; report each as it finishes.

    ``spawn``, not ``fork``: a forked child inherits numba's thread pool in whatever state
    the parent's threads left it, which can deadlock.
    """
    if not jobs:
        return
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=context)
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
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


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
