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

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ephem_core.errors import BagError

from ephem_analysis.aggregate import Condition, group_conditions
from ephem_analysis.bags import TrialResult
from ephem_analysis.discover import Failure, find_bags, read_bags
from ephem_analysis.modes_report import modes_compared, write_modes_report
from ephem_analysis.reference_format import write_reference_format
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


def _stderr_progress(label: str) -> Callable[[int, int], None]:
    state = {"last": 0.0}

    def report(done: int, total: int) -> None:
        now = time.monotonic()
        if done == total or now - state["last"] >= 2.0:
            state["last"] = now
            print(f"[analyze] {label} {done}/{total}", file=sys.stderr, flush=True)

    return report


def analyze_run(run_dir: str | Path, out_dir: str | Path | None = None, jobs: int = 1,
                quiet: bool = False, include_perturbed: bool = False) -> Analysis:
    """Analyse every bag below ``run_dir`` and write the outputs to ``out_dir`` (see the module doc).

    Raises :class:`BagError` only when no bag at all can be analysed.
    """
    run_dir = Path(run_dir)
    out = Path(out_dir) if out_dir is not None else run_dir / "analysis"
    if not run_dir.is_dir():
        raise BagError(f"{run_dir}: no such run folder")
    try:  # before reading anything: an unusable output folder is a user error, said at once
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise BagError(f"{out}: cannot create the output folder ({error.strerror or error})") from None
    bags = find_bags(run_dir, exclude=[out])
    if not bags:
        raise BagError(f"{run_dir}: no bags found (looked for folders with metadata.yaml, .mcap or .db3)")
    results, failures = read_bags(bags, jobs, None if quiet else _stderr_progress("bags read"))
    conditions, duplicates, notes = group_conditions(results, include_perturbed)
    failures = failures + duplicates
    if not results:
        raise BagError(f"{run_dir}: none of the {len(bags)} bag(s) could be read:\n  "
                       + "\n  ".join(f.message for f in failures))
    duplicate_paths = {f.path for f in duplicates}
    distinct = [r for r in results if r.path not in duplicate_paths]
    for result in distinct:
        write_trial_csv(out / "trials" / result.condition / f"{result.name}.csv", result)
    write_tidy(out, distinct, run_dir)
    for condition in conditions.values():
        write_condition_csv(out / "conditions" / f"{condition.name}.csv", condition)
        write_reference_format(out / "reference_format", condition)
    plots: list[str] = []
    findings: list[Finding] = []
    if conditions:
        write_summary_csv(out / "summary.csv", conditions)
        plots = write_plots(out, conditions)
        findings = [finding_duration(conditions), finding_size(conditions), finding_baseline(conditions)]
    write_report(out / "report.md", run_dir, conditions, results, failures, notes, plots, findings)
    if conditions and modes_compared(conditions):  # several learning modes: their own report (modes/)
        write_modes_report(out / "modes", conditions)
    return Analysis(out, results, failures, notes, conditions, findings)


if __name__ == "__main__":  # `python -m ephem_analysis.analyze` is the command line too
    from ephem_analysis.analyze_main import entry_point

    entry_point()
