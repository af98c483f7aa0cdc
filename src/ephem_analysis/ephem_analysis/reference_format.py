"""The analysis in the KT-BT reference logs' 35 columns: per trial and the condition mean.

:data:`REFERENCE_MAPPING` says what each reference column holds in ephem's
metrics; columns ephem does not measure are left empty, so the files load
with the same parser as the reference data (:mod:`ephem_analysis.reference`).
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from ephem_analysis.aggregate import Condition
from ephem_analysis.bags import TrialResult
from ephem_analysis.reference import REFERENCE_COLUMNS
from ephem_analysis.tables import write_csv

__all__ = ["REFERENCE_MAPPING", "reference_rows", "write_reference_format"]

# What each reference-log column holds in ours: a metrics column, "carrying"
# (robots carrying a target, from /world/state), "direct" (grafts of answers to
# the robot's own queries), or None (not measured: empty).
REFERENCE_MAPPING: dict[str, str | None] = {
    "Iteration": "iteration",
    "T-Red Collected": "delivered_R",
    "T- Green Collected": "delivered_G",
    "T- Yellow Collected": "delivered_Y",
    "T- Blue Collected": "delivered_B",
    "Cur. Lrn Req.": None,  # queries open now: not tracked
    "Cur. Teach Resp.": None,  # responses in flight now: not tracked
    "Cur. RandomWalk States": None,  # behaviour states are not recorded
    "Cur. Target Carry States": "carrying",
    "Cum. Lrn. Req.": "queries_sent",
    "Cum. Teach. Resp.": "responses_sent",  # every response sent (several robots may answer one query)
    "Direct Learn Cum": "direct",  # grafted - buffered - passive: also right for bags older than the modes
    "Buf Learn Cum.": "learned_buffered",  # ebu: grafts from the buffer
    "Cum. Pass Learn": "learned_passive",  # eu: grafts of overheard answers
    "Cum Targets Carried": "delivered",  # the reference's column equals its deliveries
    "Cur. Known St. Red": "know_R",
    "Cur. Known St. Green": "know_G",
    "Cur. Known St. Yellow": "know_Y",
    "Cur. Known St. Blue": "know_B",
    "Cur. 0 Cond. Known": "robots_knowing_0",
    "Cur. 1 Cond. Known": "robots_knowing_1",
    "Cur. 2 Cond. Known": "robots_knowing_2",
    "Cur. 3 Cond. Known": "robots_knowing_3",
    "Cur. 4 Cond. Known": "robots_knowing_4",
    # the colour-combination counts (columns 25..35): not tracked
    **{name.strip(): None for name in REFERENCE_COLUMNS[24:]},
}


def reference_rows(result: TrialResult) -> list[list[float | None]]:
    """The trial's rows in the reference columns (None = empty)."""
    out = []
    for row in result.rows:
        values: list[float | None] = []
        for name in REFERENCE_COLUMNS:
            source = REFERENCE_MAPPING[name.strip()]
            if source is None:
                values.append(None)
            elif source == "direct":
                values.append(float(row["grafted"] - row.get("learned_buffered", 0) - row.get("learned_passive", 0)))
            elif source == "carrying":
                # /world/state of step i (the state after i + 1 iterations): the nearest sample to row i
                carrying = result.carrying.get(int(row["iteration"]))
                values.append(None if carrying is None else float(carrying))
            else:
                values.append(float(row[source]))
        out.append(values)
    return out


def write_reference_format(out: Path, condition: Condition) -> None:
    by_iteration: dict[float, list[list[float | None]]] = defaultdict(list)
    for trial in condition.trials:
        rows = reference_rows(trial)
        write_csv(out / condition.name / f"{condition.name}_Tr_{trial.trial + 1}.csv", REFERENCE_COLUMNS, rows)
        for row in rows:
            by_iteration[row[0]].append(row)  # type: ignore[index]
    mean_rows = []
    for iteration in sorted(by_iteration):
        rows = by_iteration[iteration]
        mean_row: list[float | None] = []
        for j in range(len(REFERENCE_COLUMNS)):
            values = [value for r in rows if (value := r[j]) is not None]
            mean_row.append(float(np.mean(values)) if values else None)
        mean_rows.append(mean_row)
    write_csv(out / f"{condition.name}.csv", REFERENCE_COLUMNS, mean_rows)
