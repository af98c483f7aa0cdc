"""The default runner: trials in this process (``--jobs 1``) or in a pool of N local worker processes.

Pool workers are started with ``spawn``. With ``--backend ros`` each trial
runs on the first ROS domain from ``domain_base`` whose lock file
(``ephem_core.domain_ids``) no process holds, and holds it while it runs:
parallel trials never hear each other, nor a test run or a Dask worker on
the same host, which take the same locks.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import queue as queue_module
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from contextlib import nullcontext

from ephem_core import domain_ids

from ephem_bringup.sweep.jobs import MAX_DOMAIN, Backend, TrialJob, TrialOutcome
from ephem_bringup.sweep.progress import Progress
from ephem_bringup.sweep.trial import run_in_place

# The worker process's state, set once by _init_worker.
_progress_queue: Any = None

Record = Callable[[TrialOutcome, TrialJob], None]


def run_serial(jobs: Sequence[TrialJob], progress: Progress, record: Record) -> None:
    for job in jobs:
        record(run_locked(job, progress.step), job)


def run_pool(jobs: Sequence[TrialJob], workers: int, progress: Progress, record: Record) -> None:
    context = multiprocessing.get_context("spawn")
    progress_queue = context.Queue()
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_init_worker,
                               initargs=(progress_queue,))
    try:
        futures = {pool.submit(_pool_trial, job): job for job in jobs}
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            _drain(progress_queue, progress)
            for future in done:
                job = futures[future]
                try:
                    outcome = future.result()
                except Exception as error:  # noqa: BLE001  a worker died
                    outcome = TrialOutcome(job.name, job.spec.condition, False, 0.0, 0,
                                           f"{job.name}: worker failed: {type(error).__name__}: {error}",
                                           trial=job.spec.trial)
                record(outcome, job)
            progress.show()
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)


def run_locked(job: TrialJob, report: Callable[[str, int, int], None]) -> TrialOutcome:
    """``run_in_place`` on a ROS domain this process holds the lock of (``--backend ros``)."""
    claim = domain_ids.claimed(job.domain_base, MAX_DOMAIN) if job.backend is Backend.ROS else nullcontext(0)
    with claim as domain:
        return run_in_place(job, domain, report)


def _init_worker(progress_queue: Any) -> None:
    global _progress_queue
    _progress_queue = progress_queue


def _report(name: str, done: int, total: int) -> None:
    with contextlib.suppress(Exception):  # progress is best effort
        _progress_queue.put_nowait((name, done, total))


def _pool_trial(job: TrialJob) -> TrialOutcome:
    try:
        return run_locked(job, _report)
    except KeyboardInterrupt:
        # Stop here (the bag is closed, under .partial) instead of letting
        # the pool hand this worker the next trial.
        os._exit(130)


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started and end the workers now (their trials stay under .partial)."""
    processes = list(getattr(pool, "_processes", {}).values())  # no public API for this
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    deadline = time.monotonic() + 10.0
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
        if process.is_alive():
            process.kill()


def _drain(progress_queue: Any, progress: Progress) -> None:
    while True:
        try:
            name, done, total = progress_queue.get_nowait()
        except queue_module.Empty:
            return
        except (EOFError, OSError):
            return
        if done < total:
            progress.running[name] = done
