"""The report's plots: bands clipped to what the quantity can be, min–max below n = 3, palette, twins, seconds."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from ephem_analysis.aggregate import Condition, identical_settings
from ephem_analysis.bags import TrialResult
from ephem_analysis.metrics import COLUMNS
from ephem_analysis.report.plots import MIN_T_BAND, band, seconds_per_iteration, style, write_plots
from ephem_analysis.study import STUDY_ORDER

TOTAL = 40  # targets in the fake trials' world


def _condition(name: str, finals: list[tuple[float, float]], dt: float = 0.01, duration: int = 1000) -> Condition:
    """Trials of 1000 iterations whose targets and Knowledge% rise linearly to the given (targets, knowledge)."""
    trials = []
    for t, (targets, knowledge) in enumerate(finals):
        rows = []
        for k, iteration in enumerate(range(0, 1001, 100)):
            row = dict.fromkeys(COLUMNS, 0.0)
            row.update(iteration=iteration, delivered=targets * k / 10, knowledge_pct=knowledge * k / 10)
            rows.append(row)
        spec = {"condition": name, "trial": t, "seed": t, "iterations": 1000, "kinds": "IIIM",
                "world": {"target_counts": [TOTAL // 4] * 4, "dt": dt}, "brain": {"memory_duration": duration}}
        trials.append(TrialResult(Path(f"/x/{name}{t}"), spec, {}, rows, 1000, True, 0))
    return Condition(name, trials)


def test_two_trials_get_a_min_max_band_not_a_t_interval():
    two = _condition("T1K", [(10, 20), (30, 60)])
    for column, (lo, hi) in (("delivered", (10, 30)), ("knowledge_pct", (20, 60))):
        curve = band(two, column)
        assert curve.kind == "min-max"
        assert curve.low[-1] == lo
        assert curve.high[-1] == hi
        assert curve.mean[-1] == (lo + hi) / 2
        assert curve.low[0] == curve.high[0] == 0


def test_bands_are_clipped_to_the_range_of_the_quantity():
    # Widely spread trials: the t-interval of the mean runs past 0 and past the total / 100 %.
    spread = _condition("T1K", [(0, 0), (0, 0), (TOTAL, 100), (TOTAL, 100)])
    assert len(spread.trials) >= MIN_T_BAND
    for column, upper in (("delivered", TOTAL), ("knowledge_pct", 100)):
        curve = band(spread, column)
        x, mean, half = spread.curve(column)
        assert curve.kind == "t95"
        assert mean[-1] - half[-1] < 0
        assert mean[-1] + half[-1] > upper  # unclipped it would leave the range
        assert curve.low.min() == 0
        assert curve.high.max() == upper
        inside = (mean - half >= 0) & (mean + half <= upper)
        assert np.allclose(curve.low[inside], (mean - half)[inside])


def test_identical_settings_are_found_and_neighbours_have_distinct_colours():
    a, b, c = _condition("T20K", [(1, 1)]), _condition("M4", [(1, 1)]), _condition("T1K", [(1, 1)], duration=5)
    assert identical_settings([a, b, c]) == {"M4": "T20K"}
    colours = [style(name, k)[0] for k, name in enumerate(STUDY_ORDER)]
    assert len(set(colours)) == len(colours)
    assert all(x != y for x, y in itertools.pairwise(colours))
    assert style("demo", 0)[0] != style("other", 1)[0]


def test_seconds_axis_uses_the_trials_dt(tmp_path):
    assert seconds_per_iteration([_condition("T1K", [(1, 1)], dt=0.02)]) == 0.02
    assert seconds_per_iteration([_condition("T1K", [(1, 1)]), _condition("T2K", [(1, 1)], dt=0.02)]) is None
    made = write_plots(tmp_path, {"T20K": _condition("T20K", [(10, 20), (30, 60)]),
                                  "M4": _condition("M4", [(10, 20), (30, 60)])})
    assert made == ["targets.png", "knowledge.png", "finding1.png", "finding2.png"]
    assert all((tmp_path / name).read_bytes()[:4] == b"\x89PNG" for name in made)
