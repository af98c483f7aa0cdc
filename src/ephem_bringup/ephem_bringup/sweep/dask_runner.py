"""``sweep --dask ADDRESS``: one Dask task per pending trial, on a running scheduler or a LocalCluster.

The client submits the tasks (:func:`ephem_bringup.sweep.dask_task.run_trial_task`),
shows the steps the workers report and the trials done across the cluster,
and writes into RUN_DIR the bags that workers without access to it stream
back. A worker lost mid-trial is Dask's to handle: the scheduler gives the
task to another worker (up to ``distributed.scheduler.allowed-failures``
times, 3 by default, after which the trial counts as failed and a rerun
retries it).
"""

from __future__ import annotations

import logging
import queue
import shutil
import re
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ephem_bringup.sweep.jobs import TrialJob, TrialOutcome
from ephem_bringup.sweep.layout import SHARE_FILE, SweepError, partial_path, publish
from ephem_bringup.sweep.progress import Progress

Record = Callable[[TrialOutcome, TrialJob], None]
_ADDRESS = re.compile(r"^(?:(?:tcp|tls|ws|wss|inproc|ucx)://)?[\w.\-\[\]:]+:\d+$")


# What every worker imports when it starts (the trial's code, before the first task).
PRELOAD = ("ephem_bringup.sweep.dask_task",)


@dataclass(frozen=True)
class DaskTarget:
    """A scheduler to connect to, or the number of workers of a LocalCluster to start here."""

    address: str | None = None
    local_workers: int = 0

    @classmethod
    def parse(cls, text: str) -> DaskTarget:
        text = text.strip()
        if text.startswith("local:"):
            count = text.removeprefix("local:")
            if not count.isdigit() or int(count) < 1:
                raise SweepError(f"--dask {text}: local:N needs a number of workers N >= 1")
            return cls(local_workers=int(count))
        if not _ADDRESS.match(text):
            raise SweepError(f"--dask {text!r}: give a scheduler address such as tcp://10.0.0.1:8786, "
                             "or local:N for N workers on this machine")
        return cls(address=text)

    def __str__(self) -> str:
        return self.address or f"local:{self.local_workers}"


def _connect(target: DaskTarget) -> tuple[Any, Any]:
    """(client, cluster or None); SweepError if the scheduler cannot be reached."""
    from distributed import Client, LocalCluster

    if target.address is None:
        # One thread per worker: a trial is pure Python, two in one process would share the GIL.
        # Quiet workers: a failed trial comes back as its outcome; the rest is shutdown chatter.
        try:
            cluster = LocalCluster(n_workers=target.local_workers, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.CRITICAL, preload=list(PRELOAD))
        except (RuntimeError, OSError, TimeoutError) as error:  # a worker that died starting: "Nanny failed to start."
            raise SweepError(f"--dask {target}: the local Dask cluster did not start ({error})") from None
        return Client(cluster), cluster
    try:
        return Client(target.address, timeout=30), None
    except (OSError, TimeoutError) as error:
        raise SweepError(f"--dask {target}: cannot reach the scheduler ({error})") from None


def run_dask(jobs: Sequence[TrialJob], target: DaskTarget, progress: Progress, record: Record) -> None:
    from ephem_bringup.sweep.dask_task import run_trial_task

    client, cluster = _connect(target)
    token = uuid.uuid4().hex
    share = jobs[0].run_dir / SHARE_FILE
    topic = f"ephem-sweep-{token}"
    events: queue.Queue[Any] = queue.Queue()
    futures: dict[Any, TrialJob] = {}
    try:
        share.write_text(token + "\n", encoding="utf-8")
        client.subscribe_topic(topic, lambda event: events.put(event[1]))
        workers = len(client.scheduler_info().get("workers", {}))
        progress.say(f"[sweep] Dask scheduler {client.scheduler.address}: {workers} worker(s)"
                     + ("; waiting for some (start them with `dask worker ADDRESS`)" if not workers else ""))
        for job in jobs:
            future = client.submit(run_trial_task, job, token, topic, key=f"ephem-trial-{job.name}-{token[:8]}",
                                   pure=False)
            futures[future] = job
        pending = set(futures)
        while pending:
            time.sleep(0.2)
            _drain(events, progress)
            for future in [f for f in pending if f.done()]:
                pending.discard(future)
                job = futures[future]
                record(_collect(future, job, token), job)
            progress.show()
    except BaseException:
        # Going down on purpose: what distributed logs about cancelled tasks and closing workers is noise.
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
        if futures:
            client.cancel(list(futures), force=True)
        raise
    finally:
        _close(client, cluster)
        share.unlink(missing_ok=True)


def _drain(events: queue.Queue[Any], progress: Progress) -> None:
    from ephem_bringup.sweep.dask_task import STARTED, STEPS

    while True:
        try:
            event = events.get_nowait()
        except queue.Empty:
            return
        if event[0] == STEPS:
            _, name, done, total = event
            progress.step(name, done, total)
        elif event[0] == STARTED:
            progress.retrying(event[1])  # a rerun after a lost worker starts from step 0


def _collect(future: Any, job: TrialJob, token: str) -> TrialOutcome:
    """The trial's outcome, its streamed bag written and put in place."""
    try:
        result = future.result()
    except Exception as error:  # noqa: BLE001  lost workers (KilledWorker), or a task that raised
        return TrialOutcome(job.name, job.spec.condition, False, 0.0, 0,
                            f"{job.name}: on Dask: {type(error).__name__}: {error}", trial=job.spec.trial)
    outcome = result.outcome
    if result.logs:
        _write(job.logs, result.logs)
    if not outcome.ok or result.files is None:
        return outcome
    partial = partial_path(job.run_dir, job.spec, f"client-{token[:8]}")
    try:
        shutil.rmtree(partial, ignore_errors=True)
        _write(partial, result.files)
        publish(partial, job.final)
    except (OSError, SweepError) as error:
        return replace(outcome, ok=False, message=f"{job.name}: cannot write the streamed bag: {error}")
    return outcome


def _write(folder: Path, files: dict[str, bytes]) -> None:
    for name, data in files.items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)


def _close(client: Any, cluster: Any) -> None:
    try:
        client.close(timeout=10)
    except Exception:  # noqa: BLE001  closing is best effort: the trials' bags are safe already
        pass
    if cluster is not None:
        try:
            cluster.close(timeout=20)
        except Exception:  # noqa: BLE001
            pass
