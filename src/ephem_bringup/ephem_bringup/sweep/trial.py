"""Run one trial of a sweep into a bag folder, on whichever process or host is given the job."""

from __future__ import annotations

import shutil
import time
import traceback
from collections.abc import Callable
from pathlib import Path

from ephem_core.errors import EphemError

from ephem_bringup.swarm import run_trial_ros
from ephem_bringup.sweep.jobs import Backend, TrialJob, TrialOutcome
from ephem_bringup.sweep.layout import SweepError, partial_path, publish

# (trial name, steps done, steps in the trial)
StepReport = Callable[[str, int, int], None]


def execute(job: TrialJob, into: Path, domain_id: int, report: StepReport | None = None,
            logs: Path | None = None) -> TrialOutcome:
    """Run the trial into a closed bag at ``into`` (not renamed anywhere); never raises but for ^C."""
    spec = job.spec
    start = time.perf_counter()
    try:
        shutil.rmtree(into, ignore_errors=True)
        into.parent.mkdir(parents=True, exist_ok=True)
        if job.backend is Backend.ROS:
            rows = _run_ros(job, into, domain_id, logs if logs is not None else job.logs)
        else:
            rows = _run_inproc(job, into, report)
        if not (into / "metadata.yaml").exists():
            raise SweepError(f"{spec.name}: the trial ended without a finished bag")
    except EphemError as error:
        return _failed(job, start, str(error))
    except Exception as error:  # noqa: BLE001  a failed trial must not end the sweep
        detail = "".join(traceback.format_exception_only(type(error), error)).strip()
        return _failed(job, start, f"{spec.name}: {detail}")
    last = rows[-1] if rows else {}
    targets = last.get("delivered")
    knowledge = last.get("knowledge_pct")
    steps = int(last.get("iteration", spec.iterations))
    return TrialOutcome(spec.name, spec.condition, True, time.perf_counter() - start, steps, trial=spec.trial,
                        targets=None if targets is None else int(targets),
                        knowledge_pct=None if knowledge is None else float(knowledge))


def run_in_place(job: TrialJob, domain_id: int, report: StepReport | None = None,
                 attempt: str = "") -> TrialOutcome:
    """Run the trial under RUN_DIR/<condition>/.partial and rename its bag into place when closed."""
    partial = partial_path(job.run_dir, job.spec, attempt)
    outcome = execute(job, partial, domain_id, report)
    if not outcome.ok:
        return outcome
    try:
        publish(partial, job.final)
    except (OSError, SweepError) as error:
        return _failed(job, time.perf_counter() - outcome.seconds, f"{job.name}: cannot put the bag in place: {error}")
    if report is not None:
        report(job.name, outcome.steps, outcome.steps)
    return outcome


def _failed(job: TrialJob, start: float, message: str) -> TrialOutcome:
    return TrialOutcome(job.name, job.spec.condition, False, time.perf_counter() - start, 0, message,
                        trial=job.spec.trial)


def _run_inproc(job: TrialJob, into: Path, report: StepReport | None) -> list[dict[str, float]]:
    from ephem_analysis.bags import BagWriter

    from ephem_bringup.engine import run_trial

    spec = job.spec

    def progress(done: int, total: int) -> None:
        if report is not None:
            report(spec.name, done, total)

    with BagWriter(into, spec.to_dict(), storage=job.storage.value) as writer:
        return run_trial(spec, sinks=[writer], progress=progress,
                         progress_every=max(1, min(1000, spec.iterations // 20)))


def _run_ros(job: TrialJob, into: Path, domain_id: int, logs: Path) -> list[dict[str, float]]:
    from ephem_analysis.bags import read_bag

    spec = job.spec
    # The launcher gives ROS_DOMAIN_ID to its child processes only: this
    # process (perhaps a Dask worker running other trials) keeps its own.
    run_trial_ros(str(job.experiment), spec.condition, spec.trial, str(into), domain_id, spec.iterations,
                  storage=job.storage.value, log_dir=str(logs), quiet=True, overrides=job.overrides)
    return read_bag(into).rows
