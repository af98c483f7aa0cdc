"""``report.md``: the runs, their conditions, the summary and curves, then the study's findings if it is one.

Every run gets its conditions (with the parameters that tell them apart),
summary and curves, and links to its sub-reports (the learning modes' in
``modes/``). The paper's findings (BRIEF section 1) appear only for the
paper's design: when the run holds conditions of the study (T1K, M2, BL,
...); then those it cannot test are named with what they need.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

from ephem_analysis.aggregate import Condition, identical_settings, settings_of
from ephem_analysis.bags import TrialResult
from ephem_analysis.discover import Failure
from ephem_analysis.report.findings import TABLE_HEADER, Finding, table_row
from ephem_analysis.runs import Run
from ephem_analysis.study import STUDY_ORDER

__all__ = ["read_conditions", "write_report"]

SUB_REPORT_TITLES = {"modes/report.md": "the learning-modes report"}


def _title(sub: str) -> str:
    return SUB_REPORT_TITLES.get(sub, sub)


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines


def read_conditions(text: str) -> dict[str, dict[str, str]]:
    """The conditions table of a report.md (``_conditions_section``): condition -> {column: cell}.

    Columns are named as parameters: ``brain.memory_size`` (today's header) and
    ``memory size`` (older reports') are both ``memory_size``.
    """
    section = text.split("## Conditions", 1)[1].split("\n## ", 1)[0]
    header: list[str] = []
    table: dict[str, dict[str, str]] = {}
    for line in section.splitlines():
        if not line.startswith("| "):  # prose, and the |---| line under the header
            continue
        cells = [c.strip() for c in line.strip("|").split("|")]
        if not header:
            header = [c.removeprefix("brain.").replace(" ", "_") for c in cells]
            continue
        table[cells[0]] = dict(zip(header, cells, strict=True))
    return table


def _runs_section(runs: Sequence[Run]) -> list[str]:
    """Each run: its label, folder, experiment and what was changed (``--set``, ``--grid``)."""
    lines = ["## Runs", ""]
    rows = []
    for run in runs:
        manifest = run.manifest
        experiment = Path(str(manifest["experiment"])).name if manifest.get("experiment") else "–"
        overrides = ", ".join(f"`--set {o}`" for o in run.overrides) or "none"
        grid = ", ".join(f"`--grid {g}`" for g in run.grid) or "none"
        rows.append([run.label, f"`{run.path}`", experiment, overrides, grid, str(manifest.get("backend", "–"))])
    lines += _md_table(["label", "folder", "experiment", "overrides", "grid", "backend"], rows) + [""]
    commands = [(run.label, run.manifest.get("command")) for run in runs if run.manifest.get("command")]
    lines += [f"- {label}: `{command}`" for label, command in commands] + ([""] if commands else [])
    return lines


def _value(value: object) -> str:
    """A setting as the config file writes it (None is ``null``: unset, e.g. unlimited memory)."""
    return "null" if value is None else str(value)


def _conditions_section(conditions: dict[str, Condition], several_runs: bool) -> list[str]:
    """A row per condition: trials, iterations, robots and every parameter that differs between conditions."""
    specs = [c.spec for c in conditions.values()]
    flat = [settings_of(spec) for spec in specs]
    keys = sorted({k for f in flat for k in f if not k.startswith("robots_")})
    missing = object()
    differing = [k for k in keys if k != "iterations" and len({repr(f.get(k, missing)) for f in flat}) > 1]
    header = ["condition", *(["run"] if several_runs else []), "trials", "iterations", "robots", *differing]
    rows = []
    for c, settings in zip(conditions.values(), flat, strict=True):
        kinds = c.spec.get("kinds", "")
        robots = ", ".join(f"{kinds.count(k)} {k}" for k in "IMRGYB" if kinds.count(k))
        rows.append([c.name, *([c.label] if several_runs else []), str(len(c.trials)), str(c.spec.get("iterations")),
                     robots, *(_value(settings.get(k, "–")) for k in differing)])
    lines = ["## Conditions", ""]
    if not differing and len(conditions) > 1:
        lines += ["The conditions have the same settings (but their robots)."
                  if len({c.spec.get("kinds") for c in conditions.values()}) > 1
                  else "The conditions have the same settings.", ""]
    lines += _md_table(header, rows) + [""]
    twins = identical_settings(list(conditions.values()))
    for name, twin in twins.items():
        seeds = [sorted(str(t.spec.get("seed")) for t in conditions[n].trials) for n in (name, twin)]
        also = ", and the same seeds: the same trials" if seeds[0] == seeds[1] else " (other seeds)"
        lines += [f"{name} has the same settings as {twin}{also}; the plots draw it dotted over {twin}.", ""]
    return lines


def write_report(
    path: Path,
    runs: Sequence[Run],
    conditions: dict[str, Condition],
    results: Sequence[TrialResult],
    failures: Sequence[Failure],
    notes: Sequence[str],
    plots: Sequence[str],
    findings: Sequence[Finding],
    sub_reports: Sequence[str] = (),
) -> None:
    """``sub_reports``: paths (relative to ``path``'s folder) of the reports of parts of the analysis."""
    lines = _head(runs, results, failures, sub_reports)
    lines += _runs_section(runs) + _conditions_section(conditions, len(runs) > 1)
    if conditions:
        lines += ["## Summary", ""] + _md_table(TABLE_HEADER, [table_row(c) for c in conditions.values()]) + [""]
    if plots:
        lines += [f"![{name}]({name})" for name in plots] + [""]
    lines += _findings_sections(findings, conditions)
    if failures or notes:
        lines += ["## Bags not used", ""]
        lines += [f"- {f.message}" for f in failures] + [f"- {n}" for n in notes] + [""]
    lines += OUTPUTS_SECTION
    path.write_text("\n".join(lines), encoding="utf-8")


def _head(runs: Sequence[Run], results: Sequence[TrialResult], failures: Sequence[Failure],
          sub_reports: Sequence[str]) -> list[str]:
    """The title, what was read, the software, the links to the sub-reports and how to read the values."""
    versions = sorted({str(r.info.get("version", "?")) for r in results})
    folders = ", ".join(f"`{run.path}`" for run in runs)
    lines = [
        "# ephem run report",
        "",
        f"Run folder{'s' if len(runs) > 1 else ''} {folders}: {len(results)} bag(s) read, {len(failures)} failed; "
        f"generated {time.strftime('%Y-%m-%d %H:%M:%S')}.",
        f"Software: {'; '.join(versions)}.",
        "",
    ]
    lines += [f"**See also [{_title(sub)}]({sub})**: the comparison this run was made for." for sub in sub_reports]
    lines += [""] if sub_reports else []
    lines += [
        "Every value is the mean over trials ± the half-width of its 95 % confidence interval (Student's t, "
        "n − 1 degrees of freedom; no ± with one trial). Times to 50 % and 90 % of the targets are the first "
        "sampled iteration (every 100) at which that many were delivered, averaged over the trials that reached "
        "it. *Mean targets* is the targets-collected curve averaged over the trial (higher = faster).",
        "",
    ]
    return lines


def _findings_sections(findings: Sequence[Finding], conditions: dict[str, Condition]) -> list[str]:
    """A section per finding the run tests; then, for the paper's design, the findings it cannot test."""
    lines: list[str] = []
    untested = [f for f in findings if f.verdict == "not tested"]
    # The paper's design: the run holds conditions of the study (T1K, M2, BL, ...), which its findings compare.
    paper_design = any(c.source in STUDY_ORDER for c in conditions.values())
    for finding in (f for f in findings if f.verdict != "not tested"):
        lines += [f"## Finding {finding.number}: {finding.claim}", ""]
        lines += _md_table(finding.header, finding.table) + [""]
        lines += [f"**{finding.verdict[0].upper() + finding.verdict[1:]}.** {finding.sentence}", ""]
        lines += [f"Rule: {finding.rule}", ""]
        lines += [f"- {d}" for d in finding.details] + ([""] if finding.details else [])
    if untested and paper_design:
        lines += ["## Findings not tested by this run", ""]
        lines += [f"- Finding {f.number} ({f.claim}): {f.sentence}" for f in untested] + [""]
    return lines


# What the analysis folder holds (the module doc of ephem_analysis.analyze says it at length).
OUTPUTS_SECTION = [
    "## Outputs",
    "",
    "- `steps.parquet` / `steps.csv`: the tidy table, one row per trial and sampled iteration, keyed by "
    "condition, trial, seed, label and the parameters that differ anywhere in the runs analysed "
    "(`pd.read_parquet(\"steps.parquet\")`); `trials.parquet` / `trials.csv`: one row per trial.",
    "- `trials/[<label>/]<condition>/<condition>_trialNN.csv`: each trial's metrics every 100 iterations.",
    "- `conditions/<condition>.csv`: per iteration, `n` and `<column>_mean`, `<column>_ci95` of every column.",
    "- `reference_format/`: the same data in the KT-BT reference logs' 35 columns (per trial and condition "
    "mean); columns ephem does not measure are empty (`Cur. Lrn Req.`, `Cur. Teach Resp.`, "
    "`Cur. RandomWalk States`, the `Known St.` combinations); "
    "`Cur. Target Carry States` comes from `/world/state` (the state after iteration i + 1); "
    "`Cum. Teach. Resp.` counts every response sent.",
    "- `summary.csv`: the per-trial figures above, mean, CI and n per condition.",
    "",
]
