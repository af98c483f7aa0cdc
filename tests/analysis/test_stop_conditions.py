"""Stop conditions (issue 13): a maximum iteration count and/or KT-BT's "Target % Stop".

A trial with ``trial.stop_at_delivered: X`` ends at the first multiple of 100
iterations at which X % of its targets are delivered; the bag reader knows it
ended by its condition (a complete trial, not a cut one), and the analysis
holds its curves at their last value and says how many trials stopped early.
"""

from __future__ import annotations

import io

import pytest
from analysis_helpers import DEMO

from ephem_core.config import load_experiment
from ephem_core.errors import ConfigError

STOPPING = """\
extends: {demo}
trial: {{iterations: 3000, trials: 2}}
conditions:
  full: {{}}
  early: {{trial: {{stop_at_delivered: 5}}}}  # 2 of 32 targets: the demo delivers its second near step 1800
"""


@pytest.fixture(scope="module")
def stopping(tmp_path_factory):
    path = tmp_path_factory.mktemp("stop") / "stopping.yaml"
    path.write_text(STOPPING.format(demo=DEMO), encoding="utf-8")
    return path


def test_a_trial_stops_at_the_first_hundred_past_its_percentage(stopping):
    from ephem_bringup.engine import run_trial

    experiment = load_experiment(stopping)
    stopped = run_trial(experiment.spec("early", 0))
    full = run_trial(experiment.spec("full", 0))
    need = 0.05 * 32
    end = stopped[-1]["iteration"]
    assert end % 100 == 0
    assert end < 3000
    assert stopped[-1]["delivered"] >= need
    assert stopped[-2]["delivered"] < need
    assert stopped == full[: len(stopped)]  # the same trial, only shorter
    assert len(full) == 31
    assert full[-1]["iteration"] == 3000


def test_the_stop_condition_is_validated(stopping, tmp_path):
    for bad in (0, -5, 101, "half", True):
        path = tmp_path / "bad.yaml"
        path.write_text(f"extends: {DEMO}\ntrial: {{stop_at_delivered: {bad!r}}}\nconditions: {{c: {{}}}}\n")
        with pytest.raises(ConfigError, match=r"trial\.stop_at_delivered(\[0\])?: must be (> 0|<= 100|a number or null)"):
            load_experiment(path)
    spec = load_experiment(stopping).spec("early", 1)
    assert spec.stop_at_delivered == 5.0
    assert type(spec).from_dict(spec.to_dict()).stop_at_delivered == 5.0


@pytest.mark.slow
def test_sweep_bags_and_report_handle_trials_that_stopped_early(stopping, tmp_path):
    from ephem_analysis.analyze import analyze_run
    from ephem_analysis.bags import read_bag
    from ephem_bringup.sweep import run_sweep

    run = tmp_path / "run"
    run_sweep(stopping, run, stream=io.StringIO())
    bags = sorted((run / "early").glob("early_trial*"))
    assert len(bags) == 2
    for bag in bags:
        result = read_bag(bag)
        assert result.complete
        assert result.stopped_early
        assert result.steps < 3000
        assert result.rows[-1]["iteration"] == result.steps
    assert not read_bag(run / "full" / "full_trial00").stopped_early
    analysis = analyze_run(run)
    early = analysis.conditions["early"]
    # Both trials count, and the curves run to the longer one, the shorter holding its last value.
    assert len(early.trials) == 2
    lengths = sorted(read_bag(b).steps for b in bags)
    assert early.iterations[-1] == lengths[-1]
    report = (analysis.out_dir / "report.md").read_text()
    assert "early: 2 of 2 trials stopped early (5 % of the targets delivered" in report
    assert "their curves hold their last value" in report
