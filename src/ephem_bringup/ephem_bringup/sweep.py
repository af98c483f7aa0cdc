"""``sweep``: run an experiment's conditions x trials, one bag per trial, then analyse the run.

Usage::

    sweep EXPERIMENT.yaml --out RUN_DIR [--conditions A,B] [--trials N] [--iterations N]
          [--jobs N] [--backend inproc|ros] [--storage mcap|sqlite3] [--no-analysis]

Layout of ``RUN_DIR``::

    RUN_DIR/<condition>/<condition>_trialNN/     one finished bag per trial
    RUN_DIR/<condition>/.partial/<name>/         a trial being written
    RUN_DIR/analysis/                            the analysis (``analyze``), at the end
    RUN_DIR/logs/<name>/                         process logs of ``--backend ros`` trials
    RUN_DIR/sweep.yaml                           how the run was made (last invocation)

A trial is written under ``.partial`` and renamed into place only once its
bag is closed, so a finished-looking bag is always complete. Rerunning the
same command resumes: finished trials are skipped (after checking that
their bag was made with the same settings), unfinished ones start over.
``--jobs N`` runs N trials at a time in worker processes (``spawn``); with
``--backend ros`` each worker has its own ``ROS_DOMAIN_ID`` (10 + slot), so
parallel trials never hear each other. Progress and an ETA go to stderr.

Exit status: 0 done, 1 some trials (or bags in the analysis) failed,
2 bad arguments or config, 130 interrupted (rerun to resume).
"""

from __future__ import annotations

import argparse
import importlib
import json
import multiprocessing
import os
import queue as queue_module
import shutil
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ephem_core.cli import add_set_argument
from ephem_core.errors import ConfigError, EphemError

from ephem_core.config import TrialSpec, load_experiment

PARTIAL_DIR = ".partial"
ANALYSIS_DIR = "analysis"
DOMAIN_BASE = 10
MAX_DOMAIN = 101  # highest ROS_DOMAIN_ID that is safe on every platform
LOCK_FILE = ".sweep.lock"


class SweepError(EphemError):
    """The sweep cannot start or continue; the message says why."""


# --------------------------------------------------------------------------
# layout and resume


def bag_path(run_dir: Path, spec: TrialSpec) -> Path:
    return run_dir / spec.condition / spec.name


def partial_path(run_dir: Path, spec: TrialSpec) -> Path:
    return run_dir / spec.condition / PARTIAL_DIR / spec.name


def _normalised(data: Any) -> Any:
    return json.loads(json.dumps(data, sort_keys=True, default=list))


def _differences(stored: dict[str, Any], wanted: dict[str, Any], prefix: str = "") -> list[str]:
    out = []
    for key in sorted(set(stored) | set(wanted)):
        a, b = stored.get(key), wanted.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{key}.")
        elif a != b:
            out.append(f"{prefix}{key}: {a!r} in the bag, {b!r} now")
    return out


def is_finished(run_dir: Path, spec: TrialSpec) -> bool:
    """True if the trial's bag is in place and was made with these settings (else SweepError)."""
    from ephem_analysis.bag_reader import read_info
    from ephem_analysis.bag_writer import BagError

    path = bag_path(run_dir, spec)
    if not path.exists():
        return False
    if not (path / "metadata.yaml").exists():
        raise SweepError(f"{path} exists but is not a finished bag; move or delete it to rerun that trial")
    try:
        stored = read_info(path)["spec"]
    except BagError as error:
        raise SweepError(f"{error}; move or delete it to rerun that trial") from None
    differences = _differences(_normalised(stored), _normalised(spec.to_dict()))
    if differences:
        raise SweepError(
            f"{path} was made with other settings ({'; '.join(differences[:3])}"
            f"{'; ...' if len(differences) > 3 else ''}): use another --out, or delete it"
        )
    return True


# --------------------------------------------------------------------------
# one trial (runs in a worker process or in the main one)

_progress_queue: Any = None
_slot = 0


def _init_worker(progress_queue: Any, slots: Any) -> None:
    global _progress_queue, _slot
    _progress_queue = progress_queue
    _slot = slots.get()


@dataclass
class TrialOutcome:
    name: str
    condition: str
    ok: bool
    seconds: float
    steps: int
    message: str = ""


def run_one(job: dict[str, Any], progress: Callable[[str, int, int], None] | None = None) -> TrialOutcome:
    """Run one trial into ``job["partial"]`` and rename it to ``job["final"]``; never raises."""
    spec = TrialSpec.from_dict(job["spec"])
    partial, final = Path(job["partial"]), Path(job["final"])
    start = time.perf_counter()
    report = progress
    if report is None and _progress_queue is not None:
        def report(name: str, done: int, total: int) -> None:
            try:
                _progress_queue.put_nowait((name, done, total))
            except Exception:  # noqa: BLE001  progress is best effort
                pass
    try:
        shutil.rmtree(partial, ignore_errors=True)
        partial.parent.mkdir(parents=True, exist_ok=True)
        if job["backend"] == "ros":
            _run_ros(job, spec, partial)
        else:
            _run_inproc(spec, partial, job["storage"], report)
        if not (partial / "metadata.yaml").exists():
            raise SweepError(f"{partial}: the trial ended without a finished bag")
        final.parent.mkdir(parents=True, exist_ok=True)
        os.rename(partial, final)
    except KeyboardInterrupt:
        if _progress_queue is not None:
            # In a pool worker: stop here (the bag is closed, under .partial)
            # instead of letting the pool hand this worker the next trial.
            os._exit(130)
        raise
    except EphemError as error:
        return TrialOutcome(spec.name, spec.condition, False, time.perf_counter() - start, 0, str(error))
    except Exception as error:  # noqa: BLE001  a failed trial must not end the sweep
        detail = "".join(traceback.format_exception_only(type(error), error)).strip()
        return TrialOutcome(spec.name, spec.condition, False, time.perf_counter() - start, 0,
                            f"{spec.name}: {detail}")
    if report is not None:
        report(spec.name, spec.iterations, spec.iterations)
    return TrialOutcome(spec.name, spec.condition, True, time.perf_counter() - start, spec.iterations)


def _run_inproc(spec: TrialSpec, partial: Path, storage: str,
                report: Callable[[str, int, int], None] | None) -> None:
    from ephem_analysis.bag_writer import BagWriter

    from ephem_bringup.engine import run_trial

    def progress(done: int, total: int) -> None:
        if report is not None:
            report(spec.name, done, total)

    with BagWriter(partial, spec.to_dict(), storage=storage) as writer:
        run_trial(spec, sinks=[writer], progress=progress, progress_every=max(1, min(1000, spec.iterations // 20)))


def load_ros_runner() -> Callable[..., Any]:
    """``ephem_bringup.swarm.run_trial_ros``, or a SweepError saying why it is not available."""
    try:
        module = importlib.import_module("ephem_bringup.swarm")
    except ModuleNotFoundError as error:
        if error.name in ("ephem_bringup.swarm",):
            raise SweepError("--backend ros needs ephem_bringup.swarm (the ROS launcher), which this build "
                             "does not have; use --backend inproc") from None
        raise SweepError(f"--backend ros: cannot import ephem_bringup.swarm: {error} "
                         "(is the ROS 2 environment sourced?)") from None
    except ImportError as error:
        raise SweepError(f"--backend ros: cannot import ephem_bringup.swarm: {error}") from None
    runner = getattr(module, "run_trial_ros", None)
    if not callable(runner):
        raise SweepError("--backend ros: ephem_bringup.swarm has no run_trial_ros(spec_yaml_path, condition, "
                         "trial, bag_path, domain_id, iterations)")
    return runner


def _run_ros(job: dict[str, Any], spec: TrialSpec, partial: Path) -> None:
    import inspect

    runner = load_ros_runner()
    domain_id = DOMAIN_BASE + _slot
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    options: dict[str, Any] = {}
    accepted = inspect.signature(runner).parameters
    if "storage" in accepted:
        options["storage"] = job["storage"]
    if "log_dir" in accepted:  # RUN_DIR/logs/<trial>: the processes' logs, kept for post-mortems
        options["log_dir"] = str(Path(job["logs"]))
    if "quiet" in accepted:
        options["quiet"] = True
    if job.get("overrides"):
        options["overrides"] = job["overrides"]
    runner(job["experiment"], spec.condition, spec.trial, str(partial), domain_id, job["iterations"], **options)


# --------------------------------------------------------------------------
# progress


def _clock(seconds: float) -> str:
    seconds = max(0, int(seconds))
    return f"{seconds // 3600}:{seconds % 3600 // 60:02d}:{seconds % 60:02d}"


class Progress:
    """Trials and steps done, rate and ETA, on one stderr line (redrawn on a terminal)."""

    def __init__(self, total_trials: int, total_steps: int, skipped: int, stream: Any = None):
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.total_trials, self.total_steps, self.skipped = total_trials, total_steps, skipped
        self.done_trials = self.failed = 0
        self.done_steps = 0
        self.running: dict[str, int] = {}
        self.start = time.monotonic()
        self.last_print = 0.0

    def step(self, name: str, done: int, total: int) -> None:
        self.running[name] = done
        self.show()

    def finished(self, outcome: TrialOutcome, iterations: int) -> None:
        self.running.pop(outcome.name, None)
        self.done_trials += 1
        self.done_steps += iterations
        if not outcome.ok:
            self.failed += 1
        self.show(force=True)

    def line(self) -> str:
        elapsed = time.monotonic() - self.start
        steps = self.done_steps + sum(self.running.values())
        fraction = steps / self.total_steps if self.total_steps else 1.0
        rate = steps / elapsed if elapsed > 0 else 0.0
        eta = (self.total_steps - steps) / rate if rate > 0 else float("nan")
        text = (f"[sweep] {self.done_trials}/{self.total_trials} trials"
                f"{f' ({self.failed} failed)' if self.failed else ''}"
                f"{f', {self.skipped} already done' if self.skipped else ''}, "
                f"{100 * fraction:.1f} % of steps, {rate:,.0f} steps/s, elapsed {_clock(elapsed)}")
        if rate > 0 and steps < self.total_steps:
            text += f", ETA {_clock(eta)}"
        return text

    def show(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and (now - self.last_print < (0.5 if self.tty else 15.0)
                          or not (self.done_trials or any(self.running.values()))):
            return
        self.last_print = now
        if self.tty:
            self.stream.write("\r\033[K" + self.line())
        else:
            self.stream.write(self.line() + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()

    def say(self, text: str) -> None:
        if self.tty:
            self.stream.write("\r\033[K")
        self.stream.write(text + "\n")
        self.stream.flush()


# --------------------------------------------------------------------------
# the sweep


def _lock(run_dir: Path) -> Any:
    import fcntl

    handle = (run_dir / LOCK_FILE).open("w")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        raise SweepError(f"{run_dir}: another sweep is running on this folder") from None
    handle.write(str(os.getpid()))
    handle.flush()
    return handle


def run_sweep(
    experiment_path: Path,
    run_dir: Path,
    conditions: list[str] | None = None,
    trials: int | None = None,
    iterations: int | None = None,
    jobs: int = 1,
    backend: str = "inproc",
    storage: str = "mcap",
    stream: Any = None,
    command: str | None = None,
    overrides: Sequence[str] = (),
) -> list[TrialOutcome]:
    """Run every unfinished trial; returns the outcomes of the trials run (not of those skipped).

    ``overrides`` are ``--set KEY=VALUE`` texts (ephem_core.config.overrides).
    """
    experiment = load_experiment(experiment_path, overrides)
    specs = experiment.all_specs(conditions, trials, iterations)
    if backend == "ros":
        load_ros_runner()  # fail now, not in every worker
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise SweepError(f"{run_dir}: cannot create run folder ({error.strerror or error})") from None
    lock = _lock(run_dir)
    try:
        todo = [s for s in specs if not is_finished(run_dir, s)]
        _write_manifest(run_dir, experiment_path, specs, backend, storage, command)
        progress = Progress(len(todo), sum(s.iterations for s in todo), len(specs) - len(todo), stream)
        progress.say(f"[sweep] {experiment.name}: {len(specs)} trials, {len(specs) - len(todo)} already done, "
                     f"running {len(todo)} on {min(jobs, max(1, len(todo)))} job(s), backend {backend}, "
                     f"storage {storage}")
        jobs_data = [
            {
                "spec": s.to_dict(),
                "partial": str(partial_path(run_dir, s)),
                "final": str(bag_path(run_dir, s)),
                "backend": backend,
                "storage": storage,
                "experiment": os.path.abspath(experiment_path),
                "iterations": s.iterations,
                "overrides": list(overrides),
                "logs": str(run_dir / "logs" / s.name),
            }
            for s in todo
        ]
        outcomes: list[TrialOutcome] = []
        if jobs <= 1 or len(todo) <= 1:
            for job in jobs_data:
                outcome = run_one(job, progress=progress.step)
                _record(outcome, job, outcomes, progress)
        else:
            _run_pool(jobs_data, jobs, outcomes, progress)
        progress.close()
        for spec in specs:  # tidy: drop .partial folders left empty
            try:
                partial_path(run_dir, spec).parent.rmdir()
            except OSError:
                pass
        return outcomes
    finally:
        lock.close()


def _record(outcome: TrialOutcome, job: dict[str, Any], outcomes: list[TrialOutcome], progress: Progress) -> None:
    outcomes.append(outcome)
    progress.finished(outcome, job["iterations"])
    if not outcome.ok:
        progress.say(f"[sweep] FAILED {outcome.message}")


def _run_pool(jobs_data: list[dict[str, Any]], jobs: int, outcomes: list[TrialOutcome], progress: Progress) -> None:
    context = multiprocessing.get_context("spawn")
    progress_queue = context.Queue()
    slots = context.Queue()
    for slot in range(jobs):
        slots.put(slot)
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=context, initializer=_init_worker,
                               initargs=(progress_queue, slots))
    try:
        futures = {pool.submit(run_one, job): job for job in jobs_data}
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            _drain(progress_queue, progress)
            for future in done:
                job = futures[future]
                try:
                    outcome = future.result()
                except Exception as error:  # noqa: BLE001  a worker died
                    name = Path(job["final"]).name
                    outcome = TrialOutcome(name, Path(job["final"]).parent.name, False, 0.0, 0,
                                           f"{name}: worker failed: {type(error).__name__}: {error}")
                _record(outcome, job, outcomes, progress)
            progress.show()
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)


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


def _write_manifest(run_dir: Path, experiment_path: Path, specs: Sequence[TrialSpec], backend: str,
                    storage: str, command: str | None) -> None:
    conditions: dict[str, dict[str, int]] = {}
    for s in specs:
        entry = conditions.setdefault(s.condition, {"trials": 0, "iterations": s.iterations})
        entry["trials"] += 1
    manifest = {
        "experiment": str(experiment_path.resolve()),
        "command": command,
        "backend": backend,
        "storage": storage,
        "conditions": conditions,
        "updated": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    (run_dir / "sweep.yaml").write_text(yaml.safe_dump(manifest, sort_keys=False), encoding="utf-8")


# --------------------------------------------------------------------------
# command line


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sweep",
        description="Run an experiment's conditions x trials, one rosbag2 bag per trial in "
        "RUN_DIR/<condition>/<condition>_trialNN, resuming where a previous run stopped, then analyse RUN_DIR.",
        epilog="Exit status: 0 done, 1 some trials or bags failed, 2 bad arguments or config, 130 interrupted.",
    )
    parser.add_argument("experiment", type=Path, help="experiment YAML file, e.g. config/study.yaml")
    parser.add_argument("--out", type=Path, required=True, metavar="RUN_DIR", help="run folder (created)")
    parser.add_argument("--conditions", metavar="A,B", help="comma-separated conditions (default: all)")
    parser.add_argument("--trials", type=int, metavar="N", help="trials per condition (default: the config's)")
    parser.add_argument("--iterations", type=int, metavar="N", help="iterations per trial (default: the config's)")
    parser.add_argument("--jobs", type=int, default=1, metavar="N", help="trials run in parallel (default 1)")
    parser.add_argument("--backend", choices=("inproc", "ros"), default="inproc",
                        help="inproc: world and robots stepped in one process (default); ros: ROS 2 nodes over DDS")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="bag storage (default mcap)")
    parser.add_argument("--no-analysis", action="store_true", help="do not run the analysis at the end")
    add_set_argument(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error("--jobs must be >= 1")
    if args.backend == "ros" and DOMAIN_BASE + args.jobs - 1 > MAX_DOMAIN:
        parser.error(f"--jobs: at most {MAX_DOMAIN - DOMAIN_BASE + 1} with --backend ros (one ROS_DOMAIN_ID each)")
    if args.trials is not None and args.trials < 1:
        parser.error("--trials must be >= 1")
    if args.iterations is not None and args.iterations < 1:
        parser.error("--iterations must be >= 1")
    conditions = None
    if args.conditions:
        conditions = [c.strip() for c in args.conditions.split(",") if c.strip()]
        if not conditions:
            parser.error("--conditions: give at least one condition name")
    try:
        command = " ".join(["sweep", *(sys.argv[1:] if argv is None else argv)])
        outcomes = run_sweep(args.experiment, args.out, conditions, args.trials, args.iterations, args.jobs,
                             args.backend, args.storage, command=command, overrides=args.overrides)
    except KeyboardInterrupt:
        print("\n[sweep] interrupted; finished trials are kept, rerun the same command to resume",
              file=sys.stderr)
        return 130
    except (ConfigError, SweepError) as error:
        print(f"sweep: {error}", file=sys.stderr)
        return 2
    except EphemError as error:
        print(f"sweep: {error}", file=sys.stderr)
        return 1
    failed = [o for o in outcomes if not o.ok]
    status = 1 if failed else 0
    if failed:
        print(f"[sweep] {len(failed)} trial(s) failed: {', '.join(o.name for o in failed)}; "
              "rerun the same command to retry them", file=sys.stderr)
    if not args.no_analysis:
        from ephem_analysis.analyze import analyze_run
        from ephem_analysis.bag_writer import BagError

        try:
            analysis = analyze_run(args.out, args.out / ANALYSIS_DIR, jobs=args.jobs)
        except BagError as error:
            print(f"sweep: analysis: {error}", file=sys.stderr)
            return 1
        for failure in analysis.failures:
            print(f"sweep: analysis: FAILED {failure.message}", file=sys.stderr)
        if analysis.failures:
            status = 1
        print(f"[sweep] report: {analysis.out_dir / 'report.md'}", file=sys.stderr)
    return status


def entry_point() -> None:
    """Console script ``sweep``."""
    from ephem_core.cli import run_main

    run_main(main)


if __name__ == "__main__":
    entry_point()
