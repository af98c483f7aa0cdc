"""Two runs of the same conditions and seeds, compared per condition: each run's mean and the paired difference.

docs/results/forgetting.md was made with::

    scripts/run sweep config/study.yaml --out runs/study --jobs 2
    scripts/run sweep config/study.yaml --out runs/forget-age --conditions T1K,T2K,T5K,T10K,T20K \\
        --set brain.forgetting=subtree_age --label subtree_age --jobs 2
    scripts/run python docs/examples/paired_runs.py runs/study/analysis runs/forget-age/analysis

Any two analysis folders do (``analyze RUN_DIR`` writes one). Trials are
paired by condition and seed, so each difference (second run minus first)
is taken within one initial layout; its interval is Student's t over the
pairs (n - 1 degrees of freedom). Conditions only one run holds are left out.
Prints a markdown table per metric.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd
from ephem_analysis import stats

METRICS = {"final_knowledge_pct": "final Knowledge%", "mean_targets": "mean targets",
           "final_targets": "final targets", "forgets": "forgettings per trial"}


def mean_ci(values: pd.Series) -> str:
    """'mean ± half-width of the 95 % interval' (no ± for a single value): the analysis's own statistics."""
    mean, half, n = stats.mean_ci(values)
    return f"{mean:.2f}" if n < 2 else f"{mean:.2f} ± {half:.2f}"


def paired(first: pd.DataFrame, second: pd.DataFrame, metric: str) -> list[str]:
    """One markdown row per condition both runs hold: first, second, second - first (paired by seed)."""
    rows = []
    both = first.merge(second, on=["condition", "seed"], suffixes=("_a", "_b"))
    for condition, pairs in both.groupby("condition", observed=True, sort=False):
        difference = pairs[f"{metric}_b"] - pairs[f"{metric}_a"]
        rows.append(f"| {condition} | {len(pairs)} | {mean_ci(pairs[f'{metric}_a'])} | "
                    f"{mean_ci(pairs[f'{metric}_b'])} | {mean_ci(difference)} |")
    return rows


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    first, second = (pd.read_parquet(Path(folder) / "trials.parquet") for folder in argv)
    for frame in (first, second):
        frame["condition"] = frame["condition"].astype(str)
    names = [str(frame["label"].iloc[0]) for frame in (first, second)]
    order = list(dict.fromkeys(first["condition"]))
    first = first.set_index("condition").loc[[c for c in order if c in set(second["condition"])]].reset_index()
    for metric, title in METRICS.items():
        print(f"\n{title}\n")
        print(f"| condition | pairs | {names[0]} | {names[1]} | {names[1]} − {names[0]} |")
        print("|---|---|---|---|---|")
        print("\n".join(paired(first, second, metric)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
