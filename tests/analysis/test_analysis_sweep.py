"""sweep: layout, resume, parallel jobs, progress, argument and backend errors."""

from __future__ import annotations

import io
import shutil

import pytest

from ephem_bringup import sweep
from ephem_bringup.sweep import Progress, SweepError, TrialOutcome, run_sweep


def test_sweep_layout(study_run):
    for condition in ("T1K", "T20K", "BL", "NL"):
        for trial in (0, 1):
            assert (study_run / condition / f"{condition}_trial{trial:02d}" / "metadata.yaml").exists()
        assert not (study_run / condition / ".partial").exists()
    assert (study_run / "sweep.yaml").exists()


def test_resume_reruns_only_missing_trials(study_run, study_like, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(study_run, run)
    shutil.rmtree(run / "BL" / "BL_trial01")
    stale = run / "NL" / ".partial" / "NL_trial01"  # what a killed sweep leaves: not a finished trial
    stale.mkdir(parents=True)
    (stale / "junk").write_text("half a bag")
    before = {p: p.stat().st_mtime_ns for p in run.glob("*/*_trial*/metadata.yaml")}
    out = io.StringIO()
    outcomes = run_sweep(study_like, run, stream=out)
    assert [(o.name, o.ok) for o in outcomes] == [("BL_trial01", True)]
    assert "7 already done" in out.getvalue()
    after = {p: p.stat().st_mtime_ns for p in run.glob("*/*_trial*/metadata.yaml")}
    assert {p: t for p, t in after.items() if p in before} == before
    assert (run / "BL" / "BL_trial01" / "metadata.yaml").exists()
    assert run_sweep(study_like, run, stream=io.StringIO()) == []  # nothing left to do


def test_resume_refuses_bags_made_with_other_settings(study_run, study_like, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(study_run, run)
    with pytest.raises(SweepError, match="was made with other settings.*iterations: 300 in the bag, 200 now"):
        run_sweep(study_like, run, iterations=200, stream=io.StringIO())


@pytest.mark.subprocess
def test_parallel_jobs_and_analysis(study_like, tmp_path, capsys):
    run = tmp_path / "run"
    code = sweep.main([str(study_like), "--out", str(run), "--conditions", "T1K,NL", "--trials", "1",
                       "--iterations", "200", "--jobs", "2", "--storage", "sqlite3"])
    assert code == 0
    err = capsys.readouterr().err
    assert "running 2 on 2 job(s)" in err
    assert "2/2 trials" in err
    assert (run / "T1K" / "T1K_trial00" / "T1K_trial00.db3").exists()
    assert (run / "NL" / "NL_trial00" / "metadata.yaml").exists()
    assert (run / "analysis" / "report.md").exists()


def test_progress_shows_an_eta():
    stream = io.StringIO()
    progress = Progress(total_trials=4, total_steps=4000, skipped=1, stream=stream)
    progress.start -= 10.0  # 10 s ago
    progress.step("A", 500, 1000)
    progress.finished(TrialOutcome("B", "X", True, 1.0, 1000), 1000)
    line = progress.line()
    assert "1/4 trials" in line
    assert "1 already done" in line
    assert "37.5 % of steps" in line
    assert "ETA 0:00:1" in line


def test_argument_errors(study_like, tmp_path, capsys):
    assert sweep.main([str(study_like), "--out", str(tmp_path / "r"), "--conditions", "T1K,XX"]) == 2
    assert "unknown condition 'XX'" in capsys.readouterr().err
    assert sweep.main([str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "r")]) == 2
    assert "no such config file" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        sweep.main([str(study_like), "--out", str(tmp_path / "r"), "--jobs", "0"])
    with pytest.raises(SystemExit) as exit_info:
        sweep.main(["--help"])
    assert exit_info.value.code == 0


def test_a_line_per_finished_trial_without_a_terminal(study_run):
    from ephem_analysis.bags import read_bag

    from ephem_bringup.sweep.jobs import TrialOutcome as Outcome

    last = read_bag(study_run / "T1K" / "T1K_trial01").rows[-1]
    outcome = Outcome("T1K_trial01", "T1K", True, 2.345, 300, trial=1, targets=int(last["delivered"]),
                      knowledge_pct=last["knowledge_pct"])
    stream = io.StringIO()
    progress = Progress(total_trials=2, total_steps=600, skipped=0, stream=stream)
    progress.finished(outcome, 300)
    assert stream.getvalue() == (f"[sweep] T1K trial 1: 2.3 s, {int(last['delivered'])} targets, "
                                 f"Knowledge% {last['knowledge_pct']:.1f} [1/2 trials]\n")


def test_sweep_prints_each_trial_with_its_final_figures(study_like, study_run, tmp_path):
    from ephem_analysis.bags import read_bag

    run = tmp_path / "run"
    out = io.StringIO()
    outcomes = run_sweep(study_like, run, conditions=["T1K", "NL"], stream=out)
    assert len(outcomes) == 4
    assert all(o.ok for o in outcomes)
    lines = out.getvalue().splitlines()
    for condition in ("T1K", "NL"):
        for trial in (0, 1):
            last = read_bag(study_run / condition / f"{condition}_trial{trial:02d}").rows[-1]
            wanted = (f"[sweep] {condition} trial {trial}: ", f" s, {int(last['delivered'])} targets, "
                      f"Knowledge% {last['knowledge_pct']:.1f} [")
            assert [line for line in lines if line.startswith(wanted[0]) and wanted[1] in line], (wanted, lines)


def test_every_option_has_help_showing_its_default_and_no_markup():
    parser = sweep.build_parser()
    for action in parser._actions:
        if action.dest in ("help", "experiment"):
            continue
        assert action.help, action.dest
        assert "(default: " in action.help or "(required)" in action.help, action.dest
    text = parser.format_help()
    assert "``" not in text
    assert ":mod:" not in text
    assert "::" not in text


def test_domain_base_sets_the_ros_domain(study_like, tmp_path, monkeypatch):
    """--domain-base N: a serial ros sweep's trials run on domain N (the pool's slot k on N + k)."""
    from ephem_analysis.bags import BagWriter

    from ephem_bringup.engine import run_trial
    from ephem_bringup.sweep import trial as sweep_trial
    from ephem_core.config import load_experiment

    domains = []

    def launcher(config, condition, trial, bag, domain_id, iterations, storage, log_dir, quiet,
                 overrides=()):  # records what sweep asked for
        domains.append(domain_id)
        spec = load_experiment(config, overrides).spec(condition, trial, iterations)
        with BagWriter(bag, spec.to_dict()) as writer:
            run_trial(spec, sinks=[writer])

    monkeypatch.setattr(sweep_trial, "run_trial_ros", launcher)
    code = sweep.main([str(study_like), "--out", str(tmp_path / "r"), "--conditions", "NL", "--trials", "2",
                       "--iterations", "100", "--backend", "ros", "--domain-base", "42", "--no-analysis"])
    assert code == 0
    assert domains == [42, 42]
    with pytest.raises(SystemExit):
        sweep.main([str(study_like), "--out", str(tmp_path / "r"), "--backend", "ros", "--domain-base", "100",
                    "--jobs", "3"])


def test_a_local_ros_sweep_takes_the_domain_locks(study_like, tmp_path, monkeypatch):
    """A domain whose lock another process holds (a test run, a Dask worker) is skipped; the one used is held."""
    import os

    from ephem_analysis.bags import BagWriter

    from ephem_bringup.engine import run_trial
    from ephem_bringup.sweep import trial as sweep_trial
    from ephem_core import domain_ids
    from ephem_core.config import load_experiment

    used = []

    def launcher(config, condition, trial, bag, domain_id, iterations, storage, log_dir, quiet,
                 overrides=()):
        used.append((domain_id, domain_ids.try_lock(domain_id)))  # None: this sweep holds it now
        spec = load_experiment(config, overrides).spec(condition, trial, iterations)
        with BagWriter(bag, spec.to_dict()) as writer:
            run_trial(spec, sinks=[writer])

    monkeypatch.setattr(sweep_trial, "run_trial_ros", launcher)
    base, held = next((d, fd) for d in range(40, 90) if (fd := domain_ids.try_lock(d)) is not None)
    try:  # as if a test run held the lock of --domain-base
        code = sweep.main([str(study_like), "--out", str(tmp_path / "r"), "--conditions", "NL", "--trials", "2",
                           "--iterations", "100", "--backend", "ros", "--domain-base", str(base), "--no-analysis"])
    finally:
        os.close(held)
    assert code == 0, used
    assert len(used) == 2, used
    assert all(d > base for d, _ in used), used
    assert all(fd is None for _, fd in used), used  # the sweep held the lock of the domain it ran on
