"""Knowledge% of two runs side by side, from their tidy tables: the mean over trials and its 95 % band.

The figure beside this file (compare_modes.png) was made with::

    scripts/run sweep config/demo.yaml --out runs/qru --seeds 1-8 --set brain.learning_mode=qru --label qru
    scripts/run sweep config/demo.yaml --out runs/eu --seeds 1-8 --set brain.learning_mode=eu --label eu
    scripts/run python docs/examples/compare_modes.py runs/qru/analysis runs/eu/analysis docs/examples/compare_modes.png

Any two analysis folders do (``analyze RUN_DIR`` writes one); each run is
named by its ``label`` column. The band is Student's t interval of the mean
at each sampled iteration (n - 1 degrees of freedom), clipped to 0..100 %.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402
from scipy import stats  # noqa: E402


def knowledge_bands(steps: pd.DataFrame) -> pd.DataFrame:
    """Per label and iteration: the mean Knowledge% over trials, and the 95 % interval's half-width."""
    grouped = steps.groupby(["label", "iteration"], observed=True)["knowledge_pct"]
    table = grouped.agg(["mean", "sem", "count"]).reset_index()
    table["half"] = table["sem"] * stats.t.ppf(0.975, table["count"] - 1)
    return table


def plot(analyses: list[Path], out: Path) -> None:
    tables = [pd.read_parquet(folder / "steps.parquet") for folder in analyses]
    steps = pd.concat(tables, ignore_index=True)
    labels = list(dict.fromkeys(label for table in tables for label in table["label"].astype(str)))
    steps["label"] = pd.Categorical(steps["label"].astype(str), categories=labels, ordered=True)  # runs as given
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for label, run in knowledge_bands(steps).groupby("label", observed=True):
        n = int(run["count"].max())
        ax.plot(run["iteration"], run["mean"], lw=1.8, label=f"{label} (n = {n})")
        ax.fill_between(run["iteration"], (run["mean"] - run["half"]).clip(0, 100),
                        (run["mean"] + run["half"]).clip(0, 100), alpha=0.2, lw=0)
    ax.set(xlabel="iteration", ylabel="Knowledge %", title="Knowledge% by run (mean, 95 % band)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit("usage: compare_modes.py ANALYSIS_A ANALYSIS_B OUT.png")
    plot([Path(sys.argv[1]), Path(sys.argv[2])], Path(sys.argv[3]))
    print(sys.argv[3])
