"""analyze: outputs of a run folder, failing bags, statistics, the reference logs."""

from __future__ import annotations

import csv
import math
import shutil
from pathlib import Path

import pytest
from analysis_helpers import ROOT

from ephem_analysis import analyze_main as analyze
from ephem_analysis.stats import mean_ci, spearman, t_quantile, welch
from ephem_analysis.metrics import COLUMNS
from ephem_analysis.reference import REFERENCE_COLUMNS, load_reference, parse_reference_csv

CONDITIONS = ("T1K", "T20K", "BL", "NL")


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.fixture(scope="module")
def analysed(study_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("analysis")
    assert analyze.main([str(study_run), "--out", str(out), "--quiet"]) == 0
    return out


def test_analyze_writes_csv_plots_and_report(analysed):
    out = analysed
    for condition in CONDITIONS:
        for trial in (0, 1):
            rows = read_csv(out / "trials" / condition / f"{condition}_trial{trial:02d}.csv")
            assert list(rows[0]) == list(COLUMNS)
            assert [int(r["iteration"]) for r in rows] == list(range(0, 301, 100))
        summary = read_csv(out / "conditions" / f"{condition}.csv")
        assert summary[0]["n"] == "2"
        assert {"knowledge_pct_mean", "knowledge_pct_ci95", "delivered_mean", "delivered_ci95"} <= set(summary[0])
        with (out / "reference_format" / f"{condition}.csv").open() as handle:
            header = next(csv.reader(handle))
        assert header == list(REFERENCE_COLUMNS)
        assert (out / "reference_format" / condition / f"{condition}_Tr_2.csv").exists()
    assert read_csv(out / "conditions" / "BL.csv")[0]["knowledge_pct_mean"] == "100"
    for png in ("targets.png", "knowledge.png", "finding1.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (out / "report.md").read_text()
    for heading in ("## Summary", "## Finding 1", "## Finding 3", "## Findings not tested by this run"):
        assert heading in report
    assert "## Finding 2" not in report  # no M conditions in this run: one line says what it needs
    assert "- Finding 2 (" in report
    assert "It needs M1, M2" in report
    assert report.index("## Summary") < report.index("![targets.png]") < report.index("## Finding 1")
    assert "Rule:" in report
    assert "| T1K | 2 |" in report
    assert {r["condition"] for r in read_csv(out / "summary.csv")} == set(CONDITIONS)


def test_a_single_condition_report_shows_its_own_curves_and_no_empty_findings(study_run, tmp_path):
    run = tmp_path / "one"
    run.mkdir()
    (run / "T1K").symlink_to(study_run / "T1K", target_is_directory=True)
    assert analyze.main([str(run), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    report = (tmp_path / "out" / "report.md").read_text()
    assert "## Summary" in report
    assert "| T1K | 2 |" in report
    assert "![targets.png](targets.png)" in report
    assert "## Finding " not in report
    assert "Not tested" not in report
    assert [line[:11] for line in report.splitlines() if line.startswith("- Finding")] == [
        "- Finding 1", "- Finding 2", "- Finding 3"]


def test_reference_format_is_readable_by_the_reference_loader(analysed):
    trial = parse_reference_csv(analysed / "reference_format" / "BL" / "BL_Tr_1.csv")
    assert trial.n_robots == 10
    assert list(trial.knowledge_pct) == [100.0] * 4


def test_bad_bags_are_named_and_skipped(study_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(study_run, run)
    truncated = run / "T1K" / "T1K_trial01" / "T1K_trial01.mcap"
    truncated.write_bytes(truncated.read_bytes()[: truncated.stat().st_size // 2])
    garbage = run / "NL" / "NL_trial00" / "metadata.yaml"
    garbage.write_text("{{{ not yaml")
    unfinished = run / "BL" / "BL_trial01" / "metadata.yaml"
    unfinished.unlink()
    out = tmp_path / "out"
    assert analyze.main([str(run), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert f"FAILED {truncated.parent}: cannot read bag" in err
    assert "truncated" in err
    assert f"FAILED {garbage}: unreadable bag metadata" in err
    assert f"FAILED {unfinished.parent}: bag was never closed" in err
    assert "--recover" in err
    assert (out / "trials" / "T1K" / "T1K_trial00.csv").exists()
    assert not (out / "trials" / "T1K" / "T1K_trial01.csv").exists()
    assert read_csv(out / "conditions" / "T1K.csv")[0]["n"] == "1"
    assert (out / "report.md").exists()
    assert "T1K_trial01" in (out / "report.md").read_text()


def test_analyze_cli_errors(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        analyze.main(["--help"])
    assert exit_info.value.code == 0
    assert analyze.main([str(tmp_path / "nothing")]) == 2
    assert "no such run folder" in capsys.readouterr().err
    assert analyze.main([str(tmp_path)]) == 2
    assert "no bags found" in capsys.readouterr().err


def test_student_t_and_intervals():
    table = {1: 12.7062, 2: 4.3027, 4: 2.7764, 9: 2.2622, 19: 2.0930, 29: 2.0452, 120: 1.9799}
    for df, value in table.items():
        assert t_quantile(0.975, df) == pytest.approx(value, abs=1e-4)
    mean, half, n = mean_ci([1.0, 2.0, 3.0, 4.0])
    assert (mean, n) == (2.5, 4)
    assert half == pytest.approx(3.1824 * math.sqrt(5 / 3) / 2, rel=1e-4)
    assert math.isnan(mean_ci([5.0])[1])
    assert mean_ci([]) [2] == 0
    diff, half = welch([10, 11, 12, 13], [1, 2, 3, 4])
    assert diff == 9
    assert 0 < half < 9
    assert spearman([1, 2, 3, 4], [10, 20, 15, 40]) == pytest.approx(0.8)


def test_reference_parser_handles_blank_lines_trailing_commas_and_repeats(tmp_path):
    header = ",".join(REFERENCE_COLUMNS[:24]) + "\n"
    row = "{i},1,2,0,0,4,4,40,2,4,4,4,0,0,3,26,26,25,27,21,4,0,0,25,\n"
    path = tmp_path / "X_Tr_7.csv"
    path.write_text(header + "\n" + row.format(i=100) + "\n\n" + row.format(i=200) + row.format(i=200))
    trial = parse_reference_csv(path)
    assert trial.trial == 7
    assert list(trial.iteration) == [100, 200]
    assert list(trial.delivered) == [3, 3]
    assert trial.n_robots == 50
    assert trial.knowledge_pct[0] == pytest.approx(100 * 104 / 200)


REFERENCE = ROOT.parent / "shared" / "reference" / "ktbt-simdata"


@pytest.mark.skipif(not REFERENCE.is_dir(), reason="reference data not available")
def test_reference_data_gives_the_briefs_figures():
    import numpy as np

    el = load_reference(REFERENCE / "EL_25_25_0_0_0_0_N_25_25_25_25_200_20000")
    nl = load_reference(REFERENCE / "NL_0_0_10_10_10_10_N_45_18_19_18_200_-1")
    assert (len(el), len(nl)) == (3, 20)
    t50 = [t.iteration[np.argmax(t.delivered >= 50)] for t in el]
    assert round(np.mean(t50)) == 5367
    assert round(np.std(t50, ddof=1)) == 306
    assert round(np.mean([t.iteration[np.argmax(t.delivered >= 50)] for t in nl])) == 7022
    assert {t.n_robots for t in nl} == {40}
    assert set(np.unique(nl[0].knowledge_pct)) == {25.0}


def _fake_condition(name, duration, size, knowledge, targets, sharing=True, trials=5):
    from ephem_analysis.aggregate import Condition
    from ephem_analysis.bags import TrialResult

    results = []
    for t in range(trials):
        wobble = 0.5 * t
        rows = []
        for k, iteration in enumerate(range(0, 1001, 100)):
            row = dict.fromkeys(COLUMNS, 0.0)
            row["iteration"] = iteration
            row["knowledge_pct"] = 10 + (knowledge + wobble - 10) * k / 10
            row["delivered"] = (targets + wobble) * k / 10
            rows.append(row)
        spec = {"condition": name, "trial": t, "iterations": 1000, "kinds": "I" * 9 + "M",
                "world": {"target_counts": [25, 25, 25, 25]},
                "brain": {"memory_duration": duration, "memory_size": size, "sharing": sharing}}
        results.append(TrialResult(Path(f"/x/{name}{t}"), spec, {}, rows, 1000, True, 0))
    return Condition(name, results)


def test_finding_rules_on_synthetic_conditions():
    from ephem_analysis.report import finding_baseline, finding_duration, finding_size

    rising = {n: _fake_condition(n, d, 4, k, g) for n, d, k, g in
              (("T1K", 1000, 30, 40), ("T2K", 2000, 40, 50), ("T5K", 5000, 50, 60), ("T20K", 20000, 70, 80))}
    assert finding_duration(rising).verdict == "supported"
    flat = {n: _fake_condition(n, d, 4, 50, 60) for n, d in (("T1K", 1000), ("T5K", 5000), ("T20K", 20000))}
    assert finding_duration(flat).verdict == "not supported"
    sizes = {n: _fake_condition(n, 20000, s, k, g) for n, s, k, g in
             (("M1", 1, 30, 40), ("M2", 2, 60, 70), ("M3", 3, 61, 71), ("M4", 4, 62, 72))}
    assert finding_size(sizes).verdict == "supported"
    assert finding_size({"M1": sizes["M1"], "M4": sizes["M4"]}).verdict == "not tested"
    world = {"BL": _fake_condition("BL", 20000, 4, 100, 90), "NL": _fake_condition("NL", 20000, 4, 10, 20, False),
             "T20K": rising["T20K"], "T1K": rising["T1K"]}
    found = finding_baseline(world)
    assert found.verdict == "supported"
    assert "gap" in found.rule
    assert finding_baseline({"T1K": rising["T1K"]}).verdict == "not tested"


def test_below_the_trials_a_rule_needs_the_verdict_says_so():
    from ephem_analysis.report import finding_baseline, finding_duration, finding_size

    rising = {n: _fake_condition(n, d, 4, k, g, trials=2) for n, d, k, g in
              (("T1K", 1000, 30, 40), ("T20K", 20000, 70, 80))}
    found = finding_duration(rising)
    assert found.verdict == "not enough trials (n = 2; this rule needs ≥ 5)"
    assert "T1K 2" in found.sentence
    assert "not supported" not in found.sentence.lower()
    sizes = {n: _fake_condition(n, 20000, s, 50, 60, trials=t) for n, s, t in (("M1", 1, 5), ("M2", 2, 3), ("M4", 4, 5))}
    assert finding_size(sizes).verdict == "not enough trials (n = 3; this rule needs ≥ 5)"
    world = {"BL": _fake_condition("BL", 20000, 4, 100, 90, trials=2), "T1K": rising["T1K"]}
    assert finding_baseline(world).verdict.startswith("not enough trials (n = 2;")

