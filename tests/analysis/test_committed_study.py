"""The committed study (docs/results) through today's statistics and finding rules: the same CIs and verdicts.

The study's bags are not committed, but its per-condition data is:
``summary.csv`` holds, for every per-trial figure of every condition, the
mean, the 95 % half-width and n. From them each condition's trials are
rebuilt with exactly that mean and standard deviation (any sample with
those moments gives the same Student-t interval and the same Welch test), and
the finding rules run on them with ``ephem_analysis.stats`` (scipy.stats).
Every table row, every Welch difference with its interval, every verdict
and sentence of ``report.md`` must come out as committed. Spearman's rho
needs the trials' order, which the summary does not keep: finding 1's rho is
taken from the report, and ``test_spearman_on_tied_ranks`` checks the scipy
rank correlation on its own.
"""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import numpy as np
import pytest
from analysis_helpers import ROOT

from ephem_analysis.aggregate import FIGURES, Condition, TrialFigures
from ephem_analysis.bags import TrialResult
from ephem_analysis.metrics import COLUMNS
from ephem_analysis.report import finding_baseline, finding_duration, finding_size, read_conditions
from ephem_analysis.report.findings import table_row
from ephem_analysis.stats import spearman, t_quantile

RESULTS = ROOT / "docs" / "results"
pytestmark = pytest.mark.skipif(not (RESULTS / "summary.csv").exists(), reason="no committed study")


def _number(cell: str) -> int | float | str:
    try:
        return int(cell)
    except ValueError:
        try:
            return float(cell)
        except ValueError:
            return cell


def _report() -> dict:
    """Conditions table, and per finding: table rows, verdict line and detail lines of report.md."""
    text = (RESULTS / "report.md").read_text(encoding="utf-8")
    sections = re.split(r"^## ", text, flags=re.M)
    conditions = {name: {"trials": int(row["trials"]), "memory_duration": _number(row["memory_duration"]),
                         "memory_size": _number(row["memory_size"]), "sharing": row["sharing"] == "True"}
                  for name, row in read_conditions(text).items()}
    findings = {}
    for section in sections:
        match = re.match(r"Finding (\d): ", section)
        if not match:
            continue
        lines = section.splitlines()
        rows = [[c.strip() for c in line.strip("|").split("|")] for line in lines if line.startswith("| ")][1:]
        verdict = next(line for line in lines if line.startswith("**"))
        details = [line[2:] for line in lines if line.startswith("- ")]
        findings[int(match.group(1))] = {"rows": rows, "verdict": verdict, "details": details}
    return {"conditions": conditions, "findings": findings}


def _standard(n: int) -> np.ndarray:
    """n values with mean 0 and sample standard deviation 1."""
    base = np.arange(n, dtype=float) - (n - 1) / 2
    return base / base.std(ddof=1) if n > 1 else base


def _conditions(report: dict) -> dict[str, Condition]:
    """Conditions whose trials have the committed mean, CI and n of every per-trial figure."""
    with (RESULTS / "summary.csv").open(newline="", encoding="utf-8") as handle:
        summary = {row["condition"]: row for row in csv.DictReader(handle)}
    out = {}
    for name, row in summary.items():
        trials = int(row["trials"])
        values: dict[str, list[float]] = {}
        for figure in FIGURES:
            n = int(row[f"{figure}_n"])
            mean = float(row[f"{figure}_mean"]) if row[f"{figure}_mean"] else math.nan
            half = float(row[f"{figure}_ci95"]) if row[f"{figure}_ci95"] else 0.0
            sd = half * math.sqrt(n) / t_quantile(0.975, n - 1) if n > 1 else 0.0
            values[figure] = list(mean + sd * _standard(n)) + [math.nan] * (trials - n)  # NaN: not reached
        settings = report["conditions"][name]
        spec = {"condition": name, "iterations": 20000, "kinds": "",
                "brain": {k: settings[k] for k in ("memory_duration", "memory_size", "sharing")}}
        rows = [dict.fromkeys(COLUMNS, 0.0)]
        condition = Condition(name, [TrialResult(Path(name), spec, {}, rows, 0, True, 0) for _ in range(trials)])
        condition.figures = [TrialFigures(**{f: values[f][i] for f in FIGURES}) for i in range(trials)]
        out[name] = condition
    return out


_NUMBER = re.compile(r"(-?\d+(?:\.\d+)?)")


def _same(ours: str, theirs: str) -> bool:
    """Equal text, numbers equal to the printed precision (one unit of the last digit: a mean of exactly
    89.5 prints as 90 from the bags and may print 89 from a rebuilt sample whose float mean is 89.4999...)."""
    a, b = _NUMBER.split(ours), _NUMBER.split(theirs)
    if len(a) != len(b) or a[0::2] != b[0::2]:
        return False
    for x, y in zip(a[1::2], b[1::2], strict=True):
        unit = 10.0 ** -len(y.partition(".")[2])
        if abs(float(x) - float(y)) > unit * 1.0001:
            return False
    return True


def _same_rows(ours: list[list[str]], theirs: list[list[str]]) -> bool:
    return len(ours) == len(theirs) and all(
        len(r) == len(t) and all(_same(x, y) for x, y in zip(r, t, strict=True)) for r, t in zip(ours, theirs, strict=True))


def _check_table(finding, committed: dict) -> None:
    assert _same_rows(finding.table, committed["rows"]), (finding.table, committed["rows"])
    assert f"**{finding.verdict.capitalize()}.** {finding.sentence}" == committed["verdict"]


def test_finding_2_and_3_are_reproduced_from_the_committed_summary():
    report = _report()
    conditions = _conditions(report)
    for number, rule in ((2, finding_size), (3, finding_baseline)):
        if number not in report["findings"]:
            continue
        finding = rule(conditions)
        _check_table(finding, report["findings"][number])
        assert _same_rows([finding.details], [report["findings"][number]["details"]]), finding.details


def test_finding_1_is_reproduced_given_the_committed_spearman_rho():
    report = _report()
    if 1 not in report["findings"]:
        pytest.skip("the committed study has no finding 1")
    committed = report["findings"][1]
    finding = finding_duration(_conditions(report))
    assert _same_rows(finding.table, committed["rows"])
    rho_free = [re.sub(r"Spearman ρ = [-\d.]+(; )", r"\1", d) for d in finding.details]
    passes = []
    for ours, theirs in zip(rho_free, committed["details"], strict=True):
        rho = float(re.search(r"Spearman ρ = ([-\d.]+)", theirs).group(1))
        without = re.sub(r"Spearman ρ = [-\d.]+(; )", r"\1", theirs)
        # The Welch part (difference ± half-width) must match; the verdict is recomputed from it and rho.
        assert _same(ours.split(" → ")[0], without.split(" → ")[0]), (ours, without)
        diff, half = (float(v) for v in re.search(r"= ([-\d.]+) ± ([\d.]+) →", theirs).groups())
        ok = rho >= 0.5 and diff > 0 and abs(diff) > half
        assert theirs.endswith("passes" if ok else "fails")
        passes.append(ok)
    verdict = "Supported" if all(passes) else "Partly supported" if any(passes) else "Not supported"
    assert committed["verdict"].startswith(f"**{verdict}.**")


def test_every_condition_row_of_the_report_is_reproduced():
    report = _report()
    conditions = _conditions(report)
    rows = {row[0]: row for f in report["findings"].values() for row in f["rows"]}
    for name, row in rows.items():
        assert _same_rows([table_row(conditions[name])[:9]], [row[:9]]), name


def test_spearman_on_tied_ranks():
    """scipy's Spearman = Pearson's r of average ranks, on ties like finding 1's (a duration per 10 trials)."""
    durations = [1000] * 4 + [2000] * 4 + [20000] * 4
    values = [3, 1, 2, 2, 5, 4, 4, 6, 9, 7, 8, 8]

    def ranks(v):
        v = np.asarray(v, dtype=float)
        return np.array([np.mean(np.flatnonzero(np.sort(v) == x) + 1) for x in v])

    expected = float(np.corrcoef(ranks(durations), ranks(values))[0, 1])
    assert spearman(durations, values) == pytest.approx(expected, abs=1e-12)
    assert math.isnan(spearman([1, 1, 1], [1, 2, 3]))
    assert math.isnan(spearman([1, 2], [2, 1]))


@pytest.mark.slow
def test_the_committed_plots_can_be_redrawn_from_the_csvs(tmp_path):
    """scripts/replot_results.py: the committed study's plots, redrawn from its conditions/*.csv alone."""
    import runpy
    import shutil

    copy = tmp_path / "results"
    shutil.copytree(RESULTS, copy, ignore=shutil.ignore_patterns("*.png"))
    replot = runpy.run_path(str(ROOT / "scripts" / "replot_results.py"))
    assert replot["main"]([str(copy), "--defaults", str(ROOT / "config" / "defaults.yaml")]) == 0
    for name in ("targets.png", "knowledge.png", "finding1.png", "finding2.png"):
        assert (copy / name).read_bytes()[:4] == b"\x89PNG"
    conditions = replot["settings"](copy / "report.md")
    rebuilt = replot["rebuilt"]("T1K", copy / "conditions" / "T1K.csv",
                                {**conditions["T1K"], "world": {"target_counts": [25] * 4, "dt": 0.01}})
    with (copy / "conditions" / "T1K.csv").open(newline="") as handle:
        last = list(csv.DictReader(handle))[-1]
    x, mean, half = rebuilt.curve("knowledge_pct")
    assert mean[-1] == pytest.approx(float(last["knowledge_pct_mean"]), rel=1e-6)
    assert half[-1] == pytest.approx(float(last["knowledge_pct_ci95"]), rel=1e-5)  # the committed band, rebuilt
