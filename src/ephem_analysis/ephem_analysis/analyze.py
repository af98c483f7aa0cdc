"""The analysis of a run folder: its bags in, CSV tables, plots and a Markdown report out.

:func:`analyze_run` is the pipeline behind ``analyze RUN_DIR`` (the command
line is :mod:`ephem_analysis.analyze_main`): find the bags
(:mod:`~ephem_analysis.discover`), read them (:mod:`ephem_analysis.bags`),
group the trials into conditions (:mod:`~ephem_analysis.aggregate`), write
the tables (:mod:`~ephem_analysis.tables`,
:mod:`~ephem_analysis.reference_format`), the plots and the report
(:mod:`ephem_analysis.report`).

Every bag below ``RUN_DIR`` is read (found recursively; folders whose name
starts with a dot, such as the sweep's ``.partial``, are skipped), in any mix
of conditions and trials: a bag's condition and trial come from its
metadata. A bag that cannot be read is reported by name and skipped; the
others are analysed and the exit status is 1. Only clean trials (every
step recorded, nothing perturbed: ``TrialResult.verdict``) enter the
statistics; the others are listed in the report with why
(``include_perturbed`` keeps complete but perturbed ones, and the report
says so). Outputs in ``OUT_DIR``:

``steps.parquet`` / ``steps.csv``, ``trials.parquet`` / ``trials.csv``
    the tidy tables (:mod:`~ephem_analysis.tidy`): a row per trial and
    sampled iteration, and a row per trial, keyed by condition, trial, seed
    and the parameters that differ between conditions;
    ``pd.read_parquet("runs/x/analysis/steps.parquet")`` loads every trial.
``trials/<condition>/<condition>_trialNN.csv``
    the trial's metrics rows (every 100 iterations; columns of
    :data:`ephem_analysis.metrics.COLUMNS`).
``conditions/<condition>.csv``
    per iteration: ``n`` (trials) and, for every metrics column, ``<col>_mean``
    and ``<col>_ci95`` (half-width of the 95 % confidence interval of the
    mean, Student's t with n - 1 degrees of freedom; empty when n < 2).
``reference_format/<condition>.csv`` and ``reference_format/<condition>/<condition>_Tr_<k>.csv``
    the condition's mean, and each trial (k = trial + 1), in the 35 columns
    of the KT-BT reference logs (:data:`~ephem_analysis.reference_format.REFERENCE_MAPPING` says what each
    column holds; columns ephem does not measure are left empty).
``summary.csv``
    per condition, mean and CI of the per-trial figures of the report.
``targets.png``, ``knowledge.png``
    targets collected and Knowledge% against iterations (seconds on top), one
    line per condition (mean) with its band: 95 % CI, or min–max below 3
    trials, clipped to the quantity's range (:mod:`ephem_analysis.report.plots`);
    ``finding1.png`` / ``finding2.png`` show the duration and size conditions
    with BL and NL.
``report.md``
    the conditions, a summary row per condition and the plots, then one
    section per finding of the study (BRIEF section 1) that the run can test:
    a table, a sentence saying whether the data supports it, and the rule
    used; the findings it cannot test get a line saying what they need.
``modes/``
    when the conditions use several ``brain.learning_mode`` values: the
    learning-modes report (:mod:`ephem_analysis.modes_report`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ephem_core.errors import BagError
from ephem_core.progress import stderr_progress

from ephem_analysis.aggregate import Condition, condition_order_of, group_conditions
from ephem_analysis.bags import TrialResult
from ephem_analysis.discover import Failure, find_bags, read_bags
from ephem_analysis.modes_report import modes_compared, write_modes_report
from ephem_analysis.reference_format import write_reference_format
from ephem_analysis.runs import Run, read_run, unique_labels
from ephem_analysis.report import Finding, finding_baseline, finding_duration, finding_size, write_plots, write_report
from ephem_analysis.tables import write_condition_csv, write_summary_csv, write_trial_csv
from ephem_analysis.tidy import write_tidy

__all__ = ["Analysis", "analyze_run"]


@dataclass
class Analysis:
    out_dir: Path
    results: list[TrialResult]
    failures: list[Failure]
    notes: list[str]
    conditions: dict[str, Condition]
    findings: list[Finding]
    reports: list[Path]  # the report to read first (the learning modes' for a modes study), then the others

    @property
    def report(self) -> Path:
        return self.reports[0]


def analyze_run(run_dir: str | Path | Sequence[str | Path], out_dir: str | Path | None = None, jobs: int = 1,
                quiet: bool = False, include_perturbed: bool = False) -> Analysis:
    """Analyse every bag below ``run_dir`` (one folder, or several runs) into ``out_dir`` (see the module doc).

    Several run folders make one set of tables, keyed by condition, trial,
    seed, label and every parameter that differs anywhere in the set; they
    need ``out_dir``. Raises :class:`BagError` only when no bag at all can be
    analysed (or the folders are unusable).
    """
    run_dirs = [Path(run_dir)] if isinstance(run_dir, (str, Path)) else [Path(r) for r in run_dir]
    if not run_dirs:
        raise BagError("give at least one run folder")
    if len(run_dirs) > 1 and out_dir is None:
        raise BagError(f"{len(run_dirs)} run folders: give --out OUT_DIR for their common analysis")
    out = Path(out_dir) if out_dir is not None else run_dirs[0] / "analysis"
    for folder in run_dirs:
        if not folder.is_dir():
            raise BagError(f"{folder}: no such run folder")
    try:  # before reading anything: an unusable output folder is a user error, said at once
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise BagError(f"{out}: cannot create the output folder ({error.strerror or error})") from None
    runs = unique_labels([read_run(folder) for folder in run_dirs])
    bags, labels = _bags_of(runs, out)
    if not bags:
        raise BagError(f"{', '.join(str(r) for r in run_dirs)}: no bags found (looked for folders with "
                       "metadata.yaml, .mcap or .db3)")
    results, failures = read_bags(bags, jobs, None if quiet else stderr_progress("analyze", "bags read"))
    order = [c for run in runs for c in run.conditions]
    conditions, duplicates, notes = group_conditions(results, include_perturbed, labels, order)
    failures = failures + duplicates
    if not results:
        raise BagError(f"{', '.join(str(r) for r in run_dirs)}: none of the {len(bags)} bag(s) could be read:\n  "
                       + "\n  ".join(f.message for f in failures))
    duplicate_paths = {f.path for f in duplicates}
    position = {c: i for i, c in enumerate(condition_order_of(order, {r.condition for r in results}))}
    rank = {run.label: i for i, run in enumerate(runs)}
    distinct = sorted((r for r in results if r.path not in duplicate_paths),
                      key=lambda r: (position[r.condition], rank[labels[r.path]], r.trial, str(r.path)))
    several = len(runs) > 1
    for result in distinct:
        folder = out / "trials" / labels[result.path] if several else out / "trials"
        write_trial_csv(folder / result.condition / f"{result.name}.csv", result)
    write_tidy(out, distinct, run_dirs[0] if not several else None, labels, order)
    return _write_outputs(out, runs, conditions, results, failures, notes)


def _bags_of(runs: Sequence[Run], out: Path) -> tuple[list[Path], dict[Path, str]]:
    """Every bag of the runs (a bag reached twice, e.g. a run given twice, once) and its run's label."""
    bags: list[Path] = []
    labels: dict[Path, str] = {}
    seen: set[Path] = set()
    for run in runs:
        for bag in find_bags(run.path, exclude=[out]):
            if bag.resolve() in seen:
                continue
            seen.add(bag.resolve())
            bags.append(bag)
            labels[bag] = run.label
    return bags, labels


def _write_outputs(out: Path, runs: Sequence[Run], conditions: dict[str, Condition], results: list[TrialResult],
                   failures: list[Failure], notes: list[str]) -> Analysis:
    """Per-condition tables, plots, the findings and the reports."""
    for condition in conditions.values():
        write_condition_csv(out / "conditions" / f"{condition.name}.csv", condition)
        write_reference_format(out / "reference_format", condition)
    plots: list[str] = []
    findings: list[Finding] = []
    if conditions:
        write_summary_csv(out / "summary.csv", conditions)
        plots = write_plots(out, conditions)
        findings = [finding_duration(conditions), finding_size(conditions), finding_baseline(conditions)]
    modes = bool(conditions) and modes_compared(conditions)
    if modes:  # several learning modes: their own report (modes/), linked from report.md
        write_modes_report(out / "modes", conditions)
    write_report(out / "report.md", runs, conditions, results, failures, notes, plots, findings,
                 ["modes/report.md"] if modes else [])
    reports = [out / "modes" / "report.md", out / "report.md"] if modes else [out / "report.md"]
    return Analysis(out, results, failures, notes, conditions, findings, reports)

