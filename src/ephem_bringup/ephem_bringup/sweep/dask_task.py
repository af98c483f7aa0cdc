"""What a Dask worker runs for one trial: the bag written into the shared RUN_DIR, or streamed back.

A worker that sees the client's RUN_DIR (the share token the client wrote
there reads back the same) writes the bag under ``.partial`` and renames it
into place itself; one that does not (another host, no shared folder) writes
it to a local temporary folder and returns the files' bytes, which the
client writes and renames. Either way a bag is in place only once closed,
so a worker lost mid-trial leaves at most a ``.partial`` folder, and Dask
runs the trial again elsewhere.

For tests that interrupt a sweep or kill a worker in the middle of a trial
(tests/analysis/test_sweep_dask.py), ``EPHEM_SWEEP_HOLD=PATH`` makes the
interruption independent of the machine's speed: while the file PATH exists
and holds a number K, a trial that reports its steps (every 5 % of them,
its last step included, so before its bag is closed) waits as long as K
trials of the run are finished in RUN_DIR. No trial then finishes after the
K-th, however fast it runs, until the file is removed (or the worker is
stopped). Only workers that see RUN_DIR can count; unset, nothing waits.
"""

from __future__ import annotations

import os
import socket
import tempfile
import time
import uuid
from contextlib import AbstractContextManager, contextmanager
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

from ephem_core import domain_ids

from ephem_bringup.sweep.jobs import MAX_DOMAIN, Backend, TrialJob, TrialOutcome
from ephem_bringup.sweep.layout import SHARE_FILE, spec_differences
from ephem_bringup.sweep.trial import execute, run_in_place

# Events on the sweep's topic (Worker.log_event): a trial (re)started, or its steps so far.
STARTED, STEPS = "started", "steps"
HOLD_ENV = "EPHEM_SWEEP_HOLD"  # tests: see the module doc
HOLD_POLL = 0.05  # s between looks at the hold file and the finished trials


@dataclass(frozen=True)
class TaskResult:
    outcome: TrialOutcome
    files: dict[str, bytes] | None = None  # path relative to the bag -> bytes, when streamed back
    logs: dict[str, bytes] | None = None  # the ros backend's process logs, when streamed back


def attempt_name() -> str:
    """Unique per attempt; names the host and process, so a half bag says who left it."""
    return f"{socket.gethostname()}-{os.getpid()}-{uuid.uuid4().hex[:6]}"


def sees_run_dir(job: TrialJob, share_token: str) -> bool:
    try:
        return (job.run_dir / SHARE_FILE).read_text(encoding="utf-8").strip() == share_token
    except OSError:
        return False


def claimed_domain(base: int) -> AbstractContextManager[int]:
    """The first ROS domain from ``base`` that no process on this host holds (ephem_core.domain_ids' locks)."""
    return domain_ids.claimed(base, MAX_DOMAIN)


def _ros_spec_problem(job: TrialJob) -> str:
    """Why this worker's copy of the experiment file would not give the job's trial ('' if it would)."""
    from ephem_core.config import load_experiment
    from ephem_core.errors import EphemError

    host = socket.gethostname()
    if not job.experiment.is_file():
        return (f"{job.name}: the worker on {host} has no {job.experiment} (the ros backend's processes read it: "
                "give the workers the workspace at the same path)")
    try:
        spec = load_experiment(job.experiment, job.overrides).spec(job.spec.condition, job.spec.trial, job.spec.iterations)
    except EphemError as error:
        return f"{job.name}: on {host}: {error}"
    differences = spec_differences(spec.to_dict(), job.spec.to_dict())
    if differences:
        return f"{job.name}: {job.experiment} on {host} differs from the client's: {'; '.join(differences[:3])}"
    return ""


def finished_trials(run_dir: Path) -> int:
    """Trials finished in RUN_DIR: bags in place (RUN_DIR/<condition>/<trial>/metadata.yaml; not .partial)."""
    return sum(1 for p in run_dir.glob("*/*/metadata.yaml") if not p.parent.parent.name.startswith("."))


def hold(run_dir: Path) -> None:
    """Wait while ``EPHEM_SWEEP_HOLD``'s file exists and as many trials as it says are finished (tests only)."""
    path = os.environ.get(HOLD_ENV)
    while path:
        try:
            count = int(Path(path).read_text(encoding="utf-8").strip() or 0)
        except (OSError, ValueError):
            return  # removed (or unreadable): go on
        if finished_trials(run_dir) < count:
            return
        time.sleep(HOLD_POLL)


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def run_trial_task(job: TrialJob, share_token: str, topic: str) -> TaskResult:
    """The Dask task of one trial (see the module doc); never raises for a failed trial."""
    from distributed import get_worker

    worker = get_worker()
    attempt = attempt_name()
    host = socket.gethostname()

    def report(name: str, done: int, total: int) -> None:
        hold(job.run_dir)
        worker.log_event(topic, (STEPS, name, done, total))

    worker.log_event(topic, (STARTED, job.name, attempt, worker.address))
    if job.backend is Backend.ROS:
        problem = _ros_spec_problem(job)
        if problem:
            return TaskResult(TrialOutcome(job.name, job.spec.condition, False, 0.0, 0, problem, trial=job.spec.trial))
    with claimed_domain(job.domain_base) if job.backend is Backend.ROS else _no_domain() as domain:
        if sees_run_dir(job, share_token):
            outcome = run_in_place(job, domain, report, attempt)
            return TaskResult(replace(outcome, where=f"written by {host} into RUN_DIR"))
        with tempfile.TemporaryDirectory(prefix="ephem-sweep-") as scratch:
            bag, logs = Path(scratch) / job.name, Path(scratch) / "logs"
            outcome = execute(job, bag, domain, report, logs=logs)
            files = _files(bag) if outcome.ok else None
            log_files = _files(logs) if logs.is_dir() else None
        return TaskResult(replace(outcome, where=f"streamed from {host}"), files, log_files)


@contextmanager
def _no_domain() -> Iterator[int]:
    yield 0


def dask_setup(worker: object) -> None:
    """Preload of the workers of ``--dask local:N``: ^C is for the client, which then closes them.

    A terminal's ^C reaches the whole process group; workers that took it
    themselves would die mid-task with tracebacks instead of being closed.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
