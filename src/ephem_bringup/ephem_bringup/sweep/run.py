"""The sweep itself: plan the trials not yet finished, run them on the chosen runner, tidy up."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ephem_core.config import Experiment, TrialSpec, load_experiment
from ephem_core.errors import ConfigError

from ephem_bringup.sweep.jobs import DOMAIN_BASE, Backend, Storage, TrialJob, TrialOutcome, plan_jobs
from ephem_bringup.sweep.grid import Grid, parse_grid
from ephem_bringup.sweep.layout import (SweepError, check_manifest, is_finished, lock_run_dir, tidy_partials,
                                        write_manifest)
from ephem_bringup.sweep.local_pool import run_pool, run_serial
from ephem_bringup.sweep.progress import Progress

if TYPE_CHECKING:
    from ephem_bringup.sweep.dask_runner import DaskTarget


def run_sweep(
    experiment_path: Path,
    run_dir: Path,
    conditions: list[str] | None = None,
    trials: int | None = None,
    iterations: int | None = None,
    jobs: int = 1,
    backend: Backend | str = Backend.INPROC,
    storage: Storage | str = Storage.MCAP,
    stream: Any = None,
    command: str | None = None,
    domain_base: int = DOMAIN_BASE,
    dask: str | None = None,
    overrides: Sequence[str] = (),
    grid: Sequence[str] = (),
    seeds: Sequence[int] | None = None,
    label: str | None = None,
) -> list[TrialOutcome]:
    """Run every unfinished trial; returns the outcomes of the trials run (not of those skipped).

    ``dask`` is a scheduler address (``tcp://host:8786``) or ``local:N``;
    without it the trials run here, ``jobs`` at a time. ``overrides`` are
    ``--set KEY=VALUE`` texts (ephem_core.config.overrides), given to every trial;
    ``grid`` the ``--grid KEY=V1,V2`` texts (:mod:`~ephem_bringup.sweep.grid`),
    ``seeds`` the seeds to run (instead of ``trials``), ``label`` the run's
    name in a multi-run analysis (kept in ``sweep.yaml``).
    """
    backend, storage = Backend(backend), Storage(storage)
    experiment, crossed, conditions = _experiment(experiment_path, overrides, grid, conditions)
    specs = _specs(experiment, conditions, trials, iterations, seeds)
    target = _dask_target(dask)  # a bad address fails before anything is written
    run_dir = _created(run_dir)
    lock = lock_run_dir(run_dir)
    try:
        check_manifest(run_dir, Path(experiment_path))
        file = experiment_path if crossed is None else crossed.write(run_dir, Path(experiment_path).stem, command)
        todo = [s for s in specs if not is_finished(run_dir, s)]
        write_manifest(run_dir, experiment_path, specs, backend.value, storage.value, command,
                       "local" if target is None else f"dask {target}",
                       {"label": label, "overrides": list(overrides), "grid": list(grid),
                        "grid_file": None if crossed is None else str(file)})
        work = plan_jobs(todo, run_dir, Path(file), backend, storage, domain_base, tuple(overrides))
        progress = Progress(len(todo), sum(s.iterations for s in todo), len(specs) - len(todo), stream)
        outcomes: list[TrialOutcome] = []

        def record(outcome: TrialOutcome, job: TrialJob) -> None:
            outcomes.append(outcome)
            progress.finished(outcome, job.spec.iterations)

        where = f"on {min(jobs, max(1, len(todo)))} job(s)" if target is None else f"on Dask ({target})"
        progress.say(f"[sweep] {experiment.name}: {len(specs)} trials, {len(specs) - len(todo)} already done, "
                     f"running {len(todo)} {where}, backend {backend.value}, storage {storage.value}")
        _run(work, jobs, target, progress, record)
        progress.close()
        tidy_partials(run_dir, specs)
        return outcomes
    finally:
        lock.close()


def _experiment(path: Path, overrides: Sequence[str], grid: Sequence[str],
                conditions: list[str] | None) -> tuple[Experiment, Grid | None, list[str] | None]:
    """(the experiment, crossed with ``grid`` if given; the grid; the conditions to run, named as crossed)."""
    if not grid:
        return load_experiment(path, overrides), None, conditions
    crossed = Grid.build(path, parse_grid(grid), overrides)
    return crossed.load(Path(path).stem, overrides), crossed, crossed.select(conditions) if conditions else None


def _dask_target(dask: str | None) -> DaskTarget | None:
    if dask is None:
        return None
    from ephem_bringup.sweep.dask_runner import DaskTarget

    return DaskTarget.parse(dask)


def _created(run_dir: Path) -> Path:
    """The run folder, made if need be, as an absolute path."""
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise SweepError(f"{run_dir}: cannot create run folder ({error.strerror or error})") from None
    return run_dir.resolve()


def _run(work: list[TrialJob], jobs: int, target: DaskTarget | None, progress: Progress,
         record: Callable[[TrialOutcome, TrialJob], None]) -> None:
    """The jobs on Dask (``target``), in a pool of ``jobs`` processes, or one after the other here."""
    if not work:
        return
    if target is not None:
        from ephem_bringup.sweep.dask_runner import run_dask

        run_dask(work, target, progress, record)
    elif jobs <= 1 or len(work) <= 1:
        run_serial(work, progress, record)
    else:
        run_pool(work, jobs, progress, record)


def _specs(experiment: Experiment, conditions: Sequence[str] | None, trials: int | None, iterations: int | None,
           seeds: Sequence[int] | None) -> list[TrialSpec]:
    """The trials to run: ``trials`` per condition, or one per seed (seed = base_seed + trial)."""
    if seeds is None:
        return experiment.all_specs(conditions, trials, iterations)
    if trials is not None:
        raise ConfigError("--seeds and --trials: give one of them (--seeds names the trials)")
    specs = []
    for name in conditions or experiment.condition_names():
        base = experiment.condition(name).trial.base_seed
        below = [s for s in seeds if s < base]
        if below:
            raise ConfigError(f"--seeds: seed {below[0]} is below {experiment.where(name)}'s trial.base_seed "
                              f"({base}); a trial's seed is base_seed + trial, so its seeds start at {base} "
                              "(--set trial.base_seed=N lowers it)")
        specs += [experiment.spec(name, seed - base, iterations) for seed in seeds]
    return specs
