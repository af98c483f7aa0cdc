"""Comparing runs: sweep's --grid, --seeds and --label, the --out guard, and analyze over several runs."""

from __future__ import annotations

import io

import pandas as pd
import pytest
from analysis_helpers import DEMO

from ephem_analysis import analyze_main
from ephem_bringup.sweep import cli as sweep_cli
from ephem_bringup.sweep.grid import Grid, parse_grid, parse_seeds
from ephem_core.errors import ConfigError

SHORT = ["--iterations", "200", "--no-analysis"]


def test_grid_crosses_every_condition_and_names_them_from_their_values(study_like):
    axes = parse_grid(["brain.comm_range=1.5,3", "trial.robots.I=4,8"])
    grid = Grid.build(study_like, axes, [])
    names = list(grid.document["conditions"])
    assert len(names) == 4 * 2 * 2
    assert names[:4] == [
        "T1K_comm_range-1p5_I-4", "T1K_comm_range-1p5_I-8", "T1K_comm_range-3_I-4", "T1K_comm_range-3_I-8"]
    bl = grid.document["conditions"]["BL_comm_range-3_I-8"]
    # the file's own condition settings are kept, the grid's values merged in
    assert bl == {"trial": {"robots": {"I": 8, "M": 10}}, "brain": {"comm_range": 3.0}}
    experiment = grid.load(study_like.stem, [])
    spec = experiment.spec("T20K_comm_range-1p5_I-4")
    assert (spec.brain.comm_range, spec.brain.memory_duration, spec.kinds.count("I")) == (1.5, 20000, 4)
    assert spec.experiment == study_like.stem
    assert grid.select(["BL", "T1K_comm_range-3_I-4"]) == [
        "BL_comm_range-1p5_I-4", "BL_comm_range-1p5_I-8", "BL_comm_range-3_I-4", "BL_comm_range-3_I-8",
        "T1K_comm_range-3_I-4"]
    one = Grid.build(DEMO.parent / "defaults.yaml", parse_grid(["brain.memory_size=2,null"]), [])
    assert list(one.document["conditions"]) == ["memory_size-2", "memory_size-null"]  # no conditions: section


@pytest.mark.parametrize(("texts", "message"), [
    (["brain.comm_range"], "expected KEY=V1,V2"),
    (["brain.comm_rang=1,2"], "did you mean"),
    (["brain.comm_range=1,,2"], "an empty value"),
    (["brain.comm_range=1,x"], "must be a number"),
    (["brain.comm_range=1,1"], "given twice"),
    (["conditions.T1K.brain.comm_range=1,2"], "without conditions.NAME"),
])
def test_bad_grids_are_refused_naming_the_option(texts, message):
    with pytest.raises(ConfigError, match=message) as caught:
        parse_grid(texts)
    assert str(caught.value).startswith("--grid ")


def test_seeds_take_a_list_or_a_range():
    assert parse_seeds("1,2,5") == [1, 2, 5]
    assert parse_seeds("3-6") == [3, 4, 5, 6]
    assert parse_seeds("1..3,7,2") == [1, 2, 3, 7]
    for bad in ("", "a", "5-2", "1,-3"):
        with pytest.raises(ConfigError, match="--seeds"):
            parse_seeds(bad)


def test_a_grid_sweep_with_seeds_and_a_label(tmp_path, capsys):
    run = tmp_path / "run"
    status = sweep_cli.main([str(DEMO), "--out", str(run), "--grid", "brain.comm_range=1,3", "--seeds", "2,4",
                             "--label", "near-far", *SHORT])
    assert status == 0, capsys.readouterr().err
    assert sorted(p.name for p in (run / "demo_comm_range-1").iterdir()) == ["demo_comm_range-1_trial01",
                                                                             "demo_comm_range-1_trial03"]
    assert (run / "grid" / "demo.yaml").is_file()
    import yaml

    manifest = yaml.safe_load((run / "sweep.yaml").read_text())
    assert manifest["label"] == "near-far"
    assert manifest["grid"] == ["brain.comm_range=1,3"]
    assert manifest["experiment"] == str(DEMO.resolve())
    # seeds below the condition's base_seed (1) cannot be a trial
    assert sweep_cli.main([str(DEMO), "--out", str(tmp_path / "low"), "--seeds", "0-1", *SHORT]) == 2
    assert "--seeds: seed 0 is below" in capsys.readouterr().err


def test_out_holding_another_experiments_sweep_is_refused(tmp_path, study_like, capsys):
    run = tmp_path / "run"
    assert sweep_cli.main([str(DEMO), "--out", str(run), "--trials", "1", *SHORT]) == 0
    before = (run / "sweep.yaml").read_text()
    capsys.readouterr()
    assert sweep_cli.main([str(study_like), "--out", str(run), "--trials", "1", *SHORT]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sweep: ")
    assert str(DEMO.resolve()) in err
    assert str(study_like.resolve()) in err
    assert "another --out" in err
    assert (run / "sweep.yaml").read_text() == before


@pytest.mark.slow
def test_several_runs_make_one_set_of_tables(tmp_path, capsys):
    from ephem_bringup.sweep import run_sweep

    a, b, out = tmp_path / "a", tmp_path / "b", tmp_path / "both"
    # Same condition, same trials, other settings: told apart by their configuration, not (condition, trial).
    run_sweep(DEMO, a, trials=2, iterations=200, stream=io.StringIO(), overrides=["brain.comm_range=1.0"],
              label="near")
    run_sweep(DEMO, b, trials=2, iterations=200, stream=io.StringIO(), overrides=["brain.comm_range=3.0"])
    assert analyze_main.main([str(a), str(b), "--out", str(out), "--quiet"]) == 0
    trials = pd.read_parquet(out / "trials.parquet")
    assert list(trials.columns[:5]) == ["condition", "trial", "seed", "label", "brain.comm_range"]
    assert sorted(zip(trials.label, trials.trial, trials["brain.comm_range"], strict=True)) == [
        ("b", 0, 3.0), ("b", 1, 3.0), ("near", 0, 1.0), ("near", 1, 1.0)]
    assert list(trials.label.cat.categories) == ["near", "b"]
    assert trials.label.cat.ordered
    steps = pd.read_parquet(out / "steps.parquet")
    assert set(steps.groupby("label", observed=True).size()) == {2 * 3}  # 2 trials x rows at 0, 100, 200
    report = (out / "report.md").read_text()
    assert "| near | `" in report
    assert "`--set brain.comm_range=1.0`" in report
    assert "demo@near" in report
    assert "demo@b" in report
    assert "duplicate" not in report
    # the same run given twice: its bags are read once
    assert analyze_main.main([str(a), str(a), "--out", str(tmp_path / "twice"), "--quiet"]) == 0
    assert len(pd.read_parquet(tmp_path / "twice" / "trials.parquet")) == 2
    with pytest.raises(SystemExit):
        analyze_main.main([str(a), str(b)])  # several runs need --out
    assert "give --out" in capsys.readouterr().err


@pytest.mark.slow
def test_conditions_are_ordered_categoricals_in_the_files_order(tmp_path):
    from ephem_bringup.sweep import run_sweep

    experiment = tmp_path / "durations.yaml"
    experiment.write_text(f"extends: {DEMO}\nconditions:\n  T10K: {{brain: {{memory_duration: 10000}}}}\n"
                          "  T2K: {brain: {memory_duration: 2000}}\n  T1K: {brain: {memory_duration: 1000}}\n")
    run = tmp_path / "run"
    run_sweep(experiment, run, trials=1, iterations=100, stream=io.StringIO())
    assert analyze_main.main([str(run), "--quiet"]) == 0
    steps = pd.read_parquet(run / "analysis" / "steps.parquet")
    assert steps.condition.cat.ordered
    assert list(steps.condition.cat.categories) == ["T10K", "T2K", "T1K"]
    # without a sweep.yaml (bags gathered by hand), numbers in names sort as numbers
    (run / "sweep.yaml").unlink()
    assert analyze_main.main([str(run), "--quiet"]) == 0
    steps = pd.read_parquet(run / "analysis" / "steps.parquet")
    assert list(steps.condition.cat.categories) == ["T1K", "T2K", "T10K"]


def test_a_bag_given_twice_is_a_duplicate_by_its_fingerprint(tmp_path, capsys):
    import shutil

    from ephem_bringup.sweep import run_sweep

    run = tmp_path / "run"
    run_sweep(DEMO, run, trials=1, iterations=100, stream=io.StringIO())
    shutil.copytree(run / "demo" / "demo_trial00", run / "copy" / "demo_trial00")
    assert analyze_main.main([str(run), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "duplicate of" in err
    assert "the same configuration" in err


def test_progress_lines_carry_an_eta(capsys):
    from ephem_core.progress import Eta, stderr_progress, with_eta

    assert with_eta("progress 1000/21000 100 it/s") == "progress 1000/21000 100 it/s, ETA 0:03:20"
    assert with_eta("progress 2000/2000 100 it/s") == "progress 2000/2000 100 it/s"  # done: no ETA
    assert with_eta("trial clean") == "trial clean"
    clock = iter([0.0, 10.0, 10.0, 10.0])
    eta = Eta(40, now=lambda: next(clock))
    assert eta.text(10) == "elapsed 0:00:10, ETA 0:00:30"  # 10 of 40 in 10 s: 30 s to go
    report = stderr_progress("analyze", "bags read", every=0.0)
    report(1, 4)
    report(4, 4)
    lines = capsys.readouterr().err.splitlines()
    assert [line.split(",")[0] for line in lines] == ["[analyze] bags read 1/4", "[analyze] bags read 4/4"]
    assert "ETA" not in lines[1]  # done


def test_analyze_prints_its_progress_with_an_eta(tmp_path, capsys):
    from ephem_bringup.sweep import run_sweep

    run = tmp_path / "run"
    run_sweep(DEMO, run, trials=2, iterations=100, stream=io.StringIO())
    assert analyze_main.main([str(run)]) == 0
    err = capsys.readouterr().err
    assert "[analyze] bags read 2/2, elapsed 0:00:0" in err
