"""Redraw a committed study's plots from its per-condition CSVs, for when its bags are not at hand.

    scripts/run python scripts/replot_results.py docs/results [--defaults config/defaults.yaml]

``conditions/<condition>.csv`` holds, per sampled iteration, ``n`` and the
mean and 95 % half-width of every metrics column; ``report.md``'s conditions
table holds each condition's settings. Each condition's trials are rebuilt,
per iteration, with exactly that mean and standard deviation
(sd = ci95 · √n / t(0.975, n − 1)), which gives the same Student-t band as
the bags gave, and drawn with :func:`ephem_analysis.report.plots.write_plots`
(clipped bands, min–max below 3 trials, palette, identical settings marked,
seconds axis). The world (target counts, dt) comes from ``--defaults``.
Only the PNGs are rewritten; the CSVs and report.md stay as they are.
"""

from __future__ import annotations

import argparse
import csv
import math
import re
import sys
from pathlib import Path

import numpy as np
import yaml

from ephem_analysis.aggregate import Condition
from ephem_analysis.bags import TrialResult
from ephem_analysis.metrics import COLUMNS
from ephem_analysis.report import read_conditions
from ephem_analysis.report.plots import write_plots
from ephem_analysis.stats import t_quantile
from ephem_analysis.study import condition_sort_key


def settings(report: Path) -> dict[str, dict]:
    """condition -> (iterations, kinds, brain) from report.md's conditions table."""
    out = {}
    for name, row in read_conditions(report.read_text(encoding="utf-8")).items():
        kinds = "".join(kind * int(count) for count, kind in re.findall(r"(\d+) (\w)", row["robots"]))
        out[name] = {"iterations": int(row["iterations"]), "kinds": kinds,
                     "brain": {"memory_duration": int(row["memory_duration"]),
                               "memory_size": int(row["memory_size"]), "sharing": row["sharing"] == "True"}}
    return out


def rebuilt(name: str, table: Path, spec: dict) -> Condition:
    with table.open(newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    n = int(rows[0]["n"])
    base = np.arange(n, dtype=float) - (n - 1) / 2
    z = base / base.std(ddof=1) if n > 1 else base
    trials = [[] for _ in range(n)]
    for row in rows:
        values = {}
        for column in ("delivered", "knowledge_pct"):
            mean = float(row[f"{column}_mean"])
            half = float(row[f"{column}_ci95"] or 0.0)
            sd = half * math.sqrt(n) / t_quantile(0.975, n - 1) if n > 1 else 0.0
            values[column] = mean + sd * z
        for i in range(n):
            trial_row = dict.fromkeys(COLUMNS, 0.0)
            trial_row.update(iteration=int(row["iteration"]), delivered=values["delivered"][i],
                             knowledge_pct=values["knowledge_pct"][i])
            trials[i].append(trial_row)
    results = [TrialResult(Path(f"{name}_trial{i:02d}"), {**spec, "condition": name, "trial": i, "seed": i},
                           {}, trial_rows, spec["iterations"], True, 0) for i, trial_rows in enumerate(trials)]
    return Condition(name, results)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="replot_results", description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path, help="folder with report.md and conditions/*.csv")
    parser.add_argument("--defaults", type=Path, default=Path("config/defaults.yaml"),
                        help="the world's target counts and dt (default: config/defaults.yaml)")
    args = parser.parse_args(argv)
    world_defaults = (yaml.safe_load(args.defaults.read_text(encoding="utf-8")) or {}).get("world", {})
    world = {"target_counts": world_defaults["target_counts"], "dt": world_defaults["dt"]}
    specs = settings(args.results / "report.md")
    conditions = {name: rebuilt(name, args.results / "conditions" / f"{name}.csv", {**spec, "world": world})
                  for name, spec in sorted(specs.items(), key=lambda kv: condition_sort_key(kv[0]))}
    made = write_plots(args.results, conditions)
    print(f"{args.results}: redrew {', '.join(made)} from {len(conditions)} conditions' CSVs", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
