"""``sweep``: run an experiment's conditions x trials, one bag per trial, then analyse the run.

Usage (``sweep --help`` has every option)::

    sweep EXPERIMENT.yaml --out RUN_DIR [--conditions A,B] [--trials N | --seeds 1-10] [--iterations N]
          [--grid KEY=V1,V2 ...] [--label NAME] [--set KEY=VALUE ...]
          [--jobs N | --dask ADDRESS|local:N] [--backend inproc|ros] [--domain-base N]
          [--storage mcap|sqlite3] [--no-analysis]

Layout of ``RUN_DIR``::

    RUN_DIR/<condition>/<condition>_trialNN/     one finished bag per trial
    RUN_DIR/<condition>/.partial/<name>/         a trial being written
    RUN_DIR/analysis/                            the analysis (``analyze``), at the end
    RUN_DIR/logs/<name>/                         process logs of ``--backend ros`` trials
    RUN_DIR/grid/<experiment>.yaml               with --grid: the conditions crossed with the grid
    RUN_DIR/sweep.yaml                           how the run was made (last invocation), its label

A trial is written under ``.partial`` and renamed into place only once its
bag is closed, so a finished-looking bag is always complete. Rerunning the
same command resumes: finished trials are skipped (after checking that
their bag was made with the same settings), unfinished ones start over.
``--jobs N`` runs N trials at a time in worker processes (``spawn``); with
``--backend ros`` each trial takes the first free ``ROS_DOMAIN_ID`` from
``--domain-base`` (its lock file, as the tests and Dask workers take), so
parallel trials never hear each other, nor a test run on the same host. ``--dask`` runs the
trials on a Dask cluster instead (``docs/cluster.md``). Progress and an ETA
go to stderr, and a line per finished trial.

The modules: :mod:`.layout` (RUN_DIR, resume, lock, manifest), :mod:`.jobs`
(the typed plan), :mod:`.trial` (one trial), :mod:`.local_pool` (this
machine's runner), :mod:`.dask_runner` and :mod:`.dask_task` (the Dask
client's side and the workers'), :mod:`.progress`, :mod:`.grid` (--grid and --seeds), :mod:`.run` (the sweep)
and :mod:`.cli`.

Exit status: 0 done, 1 some trials (or bags in the analysis) failed,
2 bad arguments or config, 130 interrupted (rerun to resume).
"""

from ephem_bringup.sweep.cli import build_parser, entry_point, main
from ephem_bringup.sweep.jobs import Backend, Storage, TrialJob, TrialOutcome, plan_jobs
from ephem_bringup.sweep.layout import SweepError, bag_path, is_finished, partial_path
from ephem_bringup.sweep.progress import Progress
from ephem_bringup.sweep.run import run_sweep

__all__ = [
    "Backend", "Progress", "Storage", "SweepError", "TrialJob", "TrialOutcome", "bag_path", "build_parser",
    "entry_point", "is_finished", "main", "partial_path", "plan_jobs", "run_sweep",
]
