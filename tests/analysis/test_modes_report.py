"""The learning-modes report on synthetic conditions: grouping, the efficiency figures, the finding rules."""

from __future__ import annotations

from pathlib import Path

from ephem_analysis.metrics import COLUMNS


def _condition(name, mode, knowledge, targets, per_trial_messages, duration=None, size=None, trials=5,
               learned=("learned_direct",), kinds="I" * 9 + "M"):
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
            row["queries_sent"] = per_trial_messages * k / 10
            for column in learned:
                row[column] = 10 * k / 10
            rows.append(row)
        spec = {"condition": name, "trial": t, "seed": 1 + t, "iterations": 1000, "kinds": kinds,
                "world": {"target_counts": [25, 25, 25, 25]},
                "brain": {"memory_duration": duration, "memory_size": size, "learning_mode": mode,
                          "sharing": mode != "none"}}
        results.append(TrialResult(Path(f"/x/{name}{t}"), spec, {}, rows, 1000, True, 0))
    return Condition(name, results)


def test_groups_table_and_findings(tmp_path):
    from ephem_analysis.modes_report import groups_of, table_rows, write_modes_report

    conditions = {c.name: c for c in (
        _condition("none_U", "none", 10, 20, 0, learned=()),
        _condition("qra_U", "qra", 10, 30, 100, learned=("borrowed",)),
        _condition("qru_U", "qru", 40, 50, 100),
        _condition("eu_U", "eu", 60, 55, 100, learned=("learned_direct", "learned_passive")),
        _condition("ebu_U", "ebu", 50, 52, 100, learned=("learned_direct", "learned_buffered")),
        _condition("qru_T5K", "qru", 30, 45, 100, duration=5000, size=4),
    )}
    groups = groups_of(conditions)
    assert [g.memory for g in groups] == ["T5K, size 4", "unlimited"] or \
        [g.memory for g in groups] == ["unlimited", "T5K, size 4"]
    unlimited = next(g for g in groups if g.memory == "unlimited")
    assert list(unlimited.by_mode) == ["none", "qra", "qru", "eu", "ebu"]
    rows = {r[0]: r for r in table_rows(unlimited)}
    # 100 messages per trial over 10 subtrees (qru), 20 (eu: direct + passive), 10 borrowed (qra)
    assert rows["qru_U"][9].startswith("10.00")
    assert rows["eu_U"][9].startswith("5.00")
    assert rows["qra_U"][9].startswith("10.00")
    assert rows["none_U"][9] == "–"
    assert rows["qru_U"][10].startswith("1.9")  # 100 messages / ~51 targets
    report = write_modes_report(tmp_path / "modes", conditions).read_text()
    assert "### 1. Acting on an answer without keeping it (qra)" in report
    finding = report.split("### 3.")[1].split("### 4.")[0]
    assert "**Holds** (1 of 1 groups)" in finding  # eu: more knowledge, fewer messages per subtree
    assert "mean_knowledge +10.00 ± 0.00 (paired, n=5/5; holds)" in finding
    memory = report.split("### 7.")[1].split("###")[0]
    # Same seeds: paired by seed; the synthetic trials differ by a constant, so the CI is 0 wide.
    assert "qru: unlimited minus T5K, size 4 = +5.0 ± 0.0 Knowledge% (paired, n=5/5; holds)" in memory
    # The synthetic qra trials 1..4 rise above innate (their wobble): the rule catches it.
    assert "**Does not hold** in qra_U." in report
    flat = {"none_U": conditions["none_U"], "qra_U": _condition("qra_U", "qra", 10, 30, 100, trials=1,
                                                                learned=("borrowed",))}
    assert "**Holds** in every qra trial." in write_modes_report(tmp_path / "flat", flat).read_text()
    for name in ("knowledge.png", "targets.png", "learning.png", "modes_table.csv"):
        assert (tmp_path / "modes" / name).stat().st_size > 0


def test_below_the_trials_a_rule_needs_no_mode_comparison_holds_or_fails(tmp_path):
    from ephem_analysis.modes_report import write_modes_report

    few = {c.name: c for c in (_condition("qru_U", "qru", 40, 50, 100, trials=2),
                               _condition("eu_U", "eu", 60, 55, 100, trials=2,
                                          learned=("learned_direct", "learned_passive")),
                               _condition("qru_T5K", "qru", 30, 45, 100, duration=5000, size=4, trials=2))}
    report = write_modes_report(tmp_path / "modes", few).read_text()
    eu = report.split("### 3.")[1].split("### 4.")[0]
    assert "**Not enough trials (n = 2; this rule needs ≥ 5)** (1 group(s) compared)." in eu
    memory = report.split("### 7.")[1].split("###")[0]
    assert "n=2/2; not enough trials (n = 2; this rule needs ≥ 5))" in memory
    findings = report.split("## Findings")[1].split("### qra")[0]
    assert "does not hold" not in findings.lower()
    assert "**holds**" not in findings.lower()


def test_a_run_with_one_interacting_mode_gets_no_modes_report():
    """The paper's study (qru, and NL's none as its floor) is not a comparison of modes."""
    from ephem_analysis.modes_report import modes_compared

    one = {"T1K": _condition("T1K", "qru", 10, 20, 5, duration=1000, size=4)}
    assert not modes_compared(one)
    with_floor = {**one, "NL": _condition("NL", "none", 10, 5, 0, learned=())}
    assert not modes_compared(with_floor)
    assert modes_compared({**with_floor, "eu": _condition("eu", "eu", 12, 22, 6, duration=1000, size=4)})


def test_unpaired_conditions_fall_back_to_welch():
    from ephem_analysis.modes_report import difference

    a = _condition("eu_U", "eu", 60, 55, 100, trials=4)
    b = _condition("qru_U", "qru", 40, 50, 100, trials=3)
    diff, half, method = difference(a, b, "final_knowledge")
    assert method == "Welch"
    assert diff > 0
    assert half > 0
    diff, half, method = difference(a, _condition("qru_U", "qru", 40, 50, 100, trials=4), "final_knowledge")
    assert method == "paired"
    assert diff == 20.0
    assert half == 0.0
