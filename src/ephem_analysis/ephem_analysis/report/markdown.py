"""``report.md``: the run's conditions, its summary and curves, then a section per finding it can test.

A run of one condition (the demo) shows its own figures and curves; each of
the study's findings gets its section only when the run holds the
conditions it compares, and the others are named in one line with what
they need.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

from ephem_analysis.aggregate import Condition, identical_settings
from ephem_analysis.bags import TrialResult
from ephem_analysis.discover import Failure
from ephem_analysis.report.findings import TABLE_HEADER, Finding, table_row

__all__ = ["write_report"]


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines


def write_report(
    path: Path,
    run_dir: Path,
    conditions: dict[str, Condition],
    results: Sequence[TrialResult],
    failures: Sequence[Failure],
    notes: Sequence[str],
    plots: Sequence[str],
    findings: Sequence[Finding],
) -> None:
    versions = sorted({str(r.info.get("version", "?")) for r in results})
    lines = [
        "# ephem run report",
        "",
        f"Run folder `{run_dir}`: {len(results)} bag(s) read, {len(failures)} failed; "
        f"generated {time.strftime('%Y-%m-%d %H:%M:%S')}.",
        f"Software: {'; '.join(versions)}.",
        "",
        "Every value is the mean over trials ± the half-width of its 95 % confidence interval (Student's t, "
        "n − 1 degrees of freedom; no ± with one trial). Times to 50 % and 90 % of the targets are the first "
        "sampled iteration (every 100) at which that many were delivered, averaged over the trials that reached "
        "it. *Mean targets* is the targets-collected curve averaged over the trial (higher = faster).",
        "",
        "## Conditions",
        "",
    ]
    header = ["condition", "trials", "iterations", "robots", "memory duration", "memory size", "sharing"]
    rows = []
    for c in conditions.values():
        brain = c.spec.get("brain", {})
        kinds = c.spec.get("kinds", "")
        robots = ", ".join(f"{kinds.count(k)} {k}" for k in "IMRGYB" if kinds.count(k))
        rows.append([c.name, str(len(c.trials)), str(c.spec.get("iterations")), robots,
                     str(brain.get("memory_duration")), str(brain.get("memory_size")), str(brain.get("sharing"))])
    lines += _md_table(header, rows) + [""]
    twins = identical_settings(list(conditions.values()))
    for name, twin in twins.items():
        seeds = [sorted(str(t.spec.get("seed")) for t in conditions[n].trials) for n in (name, twin)]
        also = ", and the same seeds: the same trials" if seeds[0] == seeds[1] else " (other seeds)"
        lines += [f"{name} has the same settings as {twin}{also}; the plots draw it dotted over {twin}.", ""]
    if conditions:
        lines += ["## Summary", ""] + _md_table(TABLE_HEADER, [table_row(c) for c in conditions.values()]) + [""]
    if plots:
        lines += [f"![{name}]({name})" for name in plots] + [""]
    untested = [f for f in findings if f.verdict == "not tested"]
    for finding in (f for f in findings if f.verdict != "not tested"):
        lines += [f"## Finding {finding.number}: {finding.claim}", ""]
        lines += _md_table(finding.header, finding.table) + [""]
        lines += [f"**{finding.verdict.capitalize()}.** {finding.sentence}", ""]
        lines += [f"Rule: {finding.rule}", ""]
        lines += [f"- {d}" for d in finding.details] + ([""] if finding.details else [])
    if untested:
        lines += ["## Findings not tested by this run", ""]
        lines += [f"- Finding {f.number} ({f.claim}): {f.sentence}" for f in untested] + [""]
    if failures or notes:
        lines += ["## Bags not used", ""]
        lines += [f"- {f.message}" for f in failures] + [f"- {n}" for n in notes] + [""]
    lines += [
        "## Outputs",
        "",
        "- `steps.parquet` / `steps.csv`: the tidy table, one row per trial and sampled iteration, keyed by "
        "condition, trial, seed and the parameters that differ between conditions "
        "(`pd.read_parquet(\"steps.parquet\")`); `trials.parquet` / `trials.csv`: one row per trial.",
        "- `trials/<condition>/<condition>_trialNN.csv`: each trial's metrics every 100 iterations.",
        "- `conditions/<condition>.csv`: per iteration, `n` and `<column>_mean`, `<column>_ci95` of every column.",
        "- `reference_format/`: the same data in the KT-BT reference logs' 35 columns (per trial and condition "
        "mean); columns ephem does not measure are empty (`Cur. Lrn Req.`, `Cur. Teach Resp.`, "
        "`Cur. RandomWalk States`, the `Known St.` combinations); "
        "`Cur. Target Carry States` comes from `/world/state` (the state after iteration i + 1); "
        "`Cum. Teach. Resp.` counts every response sent.",
        "- `summary.csv`: the per-trial figures above, mean, CI and n per condition.",
        "",
    ]
    path.write_text("\n".join(lines), encoding="utf-8")
