"""The analysis' CSV tables: each trial's metrics rows, per-condition means and CIs, and the summary."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from ephem_analysis.aggregate import FIGURES, METRIC_COLUMNS, Condition
from ephem_analysis.bags import TrialResult
from ephem_analysis.metrics import COLUMNS
from ephem_analysis.stats import mean_ci

__all__ = ["fmt", "write_condition_csv", "write_csv", "write_summary_csv", "write_trial_csv"]


def fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        if not math.isfinite(value):
            return ""
        return str(int(value)) if value.is_integer() and abs(value) < 1e15 else f"{value:.6g}"
    return str(value)


def write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        for row in rows:
            writer.writerow([fmt(v) for v in row])


def write_trial_csv(path: Path, result: TrialResult) -> None:
    write_csv(path, COLUMNS, ([row[c] for c in COLUMNS] for row in result.rows))


def write_condition_csv(path: Path, condition: Condition) -> None:
    header = ["iteration", "n"] + [f"{c}_{s}" for c in METRIC_COLUMNS for s in ("mean", "ci95")]
    rows = []
    for k, iteration in enumerate(condition.iterations):
        row: list[Any] = [iteration, len(condition.series[METRIC_COLUMNS[0]][k])]
        for column in METRIC_COLUMNS:
            mean, half, _ = mean_ci(condition.series[column][k])
            row += [mean, half]
        rows.append(row)
    write_csv(path, header, rows)


def write_summary_csv(path: Path, conditions: dict[str, Condition]) -> None:
    header = ["condition", "trials"] + [f"{f}_{s}" for f in FIGURES for s in ("mean", "ci95", "n")]
    rows = []
    for condition in conditions.values():
        row: list[Any] = [condition.name, len(condition.trials)]
        for figure in FIGURES:
            row += list(condition.stat(figure))
        rows.append(row)
    write_csv(path, header, rows)
