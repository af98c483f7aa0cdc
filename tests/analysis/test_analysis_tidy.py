"""analyze's tidy tables (steps, trials) loaded with pandas, and bags reached through symlinks."""

from __future__ import annotations

import pandas as pd
import pytest

from ephem_analysis import analyze_main
from ephem_analysis.discover import find_bags
from ephem_analysis.tidy import KEY_COLUMNS, STEP_COLUMNS, TRIAL_FIGURES

CONDITIONS = ("T1K", "T20K", "BL", "NL")
TRIALS = 2
ROWS_PER_TRIAL = 300 // 100 + 1  # rows at iterations 0, 100, 200, 300


@pytest.fixture(scope="module")
def analysed(study_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("tidy")
    assert analyze_main.main([str(study_run), "--out", str(out), "--quiet"]) == 0
    return out


def test_steps_table_has_every_trial_and_iteration(analysed):
    steps = pd.read_parquet(analysed / "steps.parquet")
    columns = list(steps.columns)
    parameters = columns[len(KEY_COLUMNS):columns.index("iteration")]
    assert columns == [*KEY_COLUMNS, *parameters, *STEP_COLUMNS]
    # The parameters that differ between the study-like conditions, and only those.
    assert {"brain.memory_duration", "brain.sharing", "robots_I", "robots_M"} <= set(parameters)
    assert all(steps.groupby("condition")[p].first().nunique() > 1 for p in parameters)
    required = {"time_s", "targets", "targets_R", "targets_G", "targets_Y", "targets_B", "knowledge_pct",
                "knowing_R", "knowing_G", "knowing_Y", "knowing_B", "queries", "responses", "grafts",
                "evictions", "forgets"}
    assert required <= set(steps.columns)
    assert len(steps) == len(CONDITIONS) * TRIALS * ROWS_PER_TRIAL
    assert sorted(steps["condition"].unique()) == sorted(CONDITIONS)
    assert steps.groupby(["condition", "trial"]).size().eq(ROWS_PER_TRIAL).all()
    assert sorted(steps["iteration"].unique()) == [0, 100, 200, 300]
    assert (steps["time_s"] == steps["iteration"] * 0.02).all()  # dt = 0.02 s (KTBT-MECHANISMS.md §6)
    bl = steps[steps["condition"] == "BL"]
    assert (bl["robots_I"] == 0).all()
    assert (bl["robots_M"] == 10).all()
    assert (bl["knowledge_pct"] == 100).all()
    assert not steps[steps["condition"] == "NL"]["brain.sharing"].any()
    assert (steps["targets"] == steps[["targets_R", "targets_G", "targets_Y", "targets_B"]].sum(axis=1)).all()
    # seed = base seed + trial, the same in every condition
    assert steps.groupby("trial")["seed"].nunique().eq(1).all()
    csv = pd.read_csv(analysed / "steps.csv")
    assert list(csv.columns) == list(steps.columns)
    assert len(csv) == len(steps)
    assert (csv["knowledge_pct"].to_numpy() == steps["knowledge_pct"].to_numpy()).all()


def test_trials_table_matches_the_per_trial_csvs(analysed):
    trials = pd.read_parquet(analysed / "trials.parquet")
    assert len(trials) == len(CONDITIONS) * TRIALS
    assert list(trials.columns)[:4] == KEY_COLUMNS
    assert set(TRIAL_FIGURES) <= set(trials.columns)
    assert trials["complete"].all()
    assert (trials["steps"] == 300).all()
    assert sorted(trials["bag"]) == sorted(f"{c}/{c}_trial{t:02d}" for c in CONDITIONS for t in range(TRIALS))
    steps = pd.read_parquet(analysed / "steps.parquet")
    last = steps[steps["iteration"] == 300].set_index(["condition", "trial"])
    for row in trials.itertuples():
        assert row.final_targets == last.loc[(row.condition, row.trial), "targets"]
        assert row.final_knowledge_pct == last.loc[(row.condition, row.trial), "knowledge_pct"]
        # the learning modes' figures: these trials learn by asking only (qru) or not at all (NL)
        at_end = last.loc[(row.condition, row.trial)]
        assert row.learned_direct == at_end["grafts"]
        assert row.learned_passive == row.learned_buffered == 0
        messages = at_end["queries"] + at_end["responses"]
        if row.learned_direct:
            assert row.messages_per_subtree == pytest.approx(messages / row.learned_direct)
    assert len(pd.read_csv(analysed / "trials.csv")) == len(trials)


def test_symlinked_bags_are_found_and_analysed(study_run, tmp_path):
    """A run folder that gathers bags by symlinks (to bag folders and to a whole condition) is analysed."""
    run = tmp_path / "gathered"
    run.mkdir()
    (run / "T1K").symlink_to(study_run / "T1K", target_is_directory=True)
    (run / "BL_first").symlink_to(study_run / "BL" / "BL_trial00", target_is_directory=True)
    (run / "again").symlink_to(run, target_is_directory=True)  # a cycle: must not loop or count twice
    assert [p.name for p in find_bags(run)] == ["BL_first", "T1K_trial00", "T1K_trial01"]
    out = tmp_path / "out"
    assert analyze_main.main([str(run), "--out", str(out), "--quiet"]) == 0
    trials = pd.read_parquet(out / "trials.parquet")
    assert sorted(zip(trials["condition"], trials["trial"], strict=True)) == [("BL", 0), ("T1K", 0), ("T1K", 1)]
    assert (out / "trials" / "BL" / "BL_trial00.csv").exists()
