"""The reference data ephem ships (data/reference/ktbt/grid.csv.gz) and the reader's column correction."""

from __future__ import annotations

import numpy as np
import pytest
from analysis_helpers import ROOT

from ephem_analysis.reference import REFERENCE_COLUMNS, load_grid, parse_reference_csv, write_grid
from ephem_core.errors import ReferenceDataError

GRID = ROOT / "data" / "reference" / "ktbt" / "grid.csv.gz"


def test_the_shipped_grid_gives_the_reference_figures():
    sets = load_grid(GRID)
    el, nl = sets["EL_25_25"], sets["NL"]
    assert (len(el), len(nl)) == (3, 20)
    assert all(np.all(np.diff(t.iteration) == 100) for t in el + nl)
    t50 = [t.iteration[np.argmax(t.delivered >= 50)] for t in el]
    assert round(np.mean(t50)) == 5367
    assert round(np.std(t50, ddof=1)) == 306
    assert {t.n_robots for t in nl} == {40}
    assert set(np.unique(nl[0].knowledge_pct)) == {25.0}
    assert "Known St. RG" in nl[0].data
    assert "Known St. RG" not in el[0].data  # the 2021 logs have none


def test_the_mislabelled_two_colour_columns_are_read_under_what_they_count(tmp_path):
    # The build writes RY, RB, RG under the header's RG, RY, RB (KTBT-MECHANISMS.md section 7).
    header = ",".join(REFERENCE_COLUMNS) + ",\n"
    values = [100, 0, 0, 0, 0] + [0] * 10 + [5, 5, 5, 5, 0, 0, 0, 0, 5] + [1, 2, 3, 0, 0, 0, 0, 0, 0, 0, 0]
    path = tmp_path / "NL_x_Tr_1.csv"
    path.write_text(header + ",".join(map(str, values)) + ",\n")
    trial = parse_reference_csv(path)
    assert (trial.data["Known St. RY"][0], trial.data["Known St. RB"][0], trial.data["Known St. RG"][0]) == (1, 2, 3)
    out = tmp_path / "grid.csv"
    write_grid({"NL": [trial]}, out)
    again = load_grid(out)["NL"][0]
    assert again.data["Known St. RG"][0] == 3
    assert again.data["Known St. RY"][0] == 1


def test_a_file_that_is_no_grid_is_refused(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(ReferenceDataError, match="not a reference grid"):
        load_grid(bad)
