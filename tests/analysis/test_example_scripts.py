"""docs/examples/: the scripts run on two runs' tidy tables and make their figure."""

from __future__ import annotations

import io
import runpy

import pandas as pd
import pytest
from analysis_helpers import DEMO, ROOT

EXAMPLES = ROOT / "docs" / "examples"


@pytest.mark.slow
def test_compare_modes_plots_two_runs_with_95_percent_bands(tmp_path):
    from ephem_analysis.analyze import analyze_run
    from ephem_bringup.sweep import run_sweep

    for mode in ("qru", "none"):
        run = tmp_path / mode
        run_sweep(DEMO, run, seeds=[1, 2, 3], iterations=200, stream=io.StringIO(),
                  overrides=[f"brain.learning_mode={mode}"], label=mode)
        analyze_run(run, quiet=True)
    example = runpy.run_path(str(EXAMPLES / "compare_modes.py"))
    out = tmp_path / "figure.png"
    example["plot"]([tmp_path / "qru" / "analysis", tmp_path / "none" / "analysis"], out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    steps = pd.read_parquet(tmp_path / "qru" / "analysis" / "steps.parquet")
    bands = example["knowledge_bands"](steps)
    last = bands[bands.iteration == 200].iloc[0]
    values = steps[steps.iteration == 200]["knowledge_pct"]
    assert last["count"] == 3
    assert abs(last["mean"] - values.mean()) < 1e-9
    from scipy import stats

    assert abs(last["half"] - values.sem() * stats.t.ppf(0.975, 2)) < 1e-9


def test_the_committed_figure_is_there():
    assert (EXAMPLES / "compare_modes.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
