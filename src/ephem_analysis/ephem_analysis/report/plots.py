"""The report's figures: targets collected and Knowledge% against iterations, a line per condition."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ephem_analysis.aggregate import Condition
from ephem_analysis.study import DURATION_CONDITIONS, SIZE_CONDITIONS

__all__ = ["write_plots"]


def _plot(path: Path, conditions: Sequence[Condition], panels: Sequence[tuple[str, str]], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(6.5 * len(panels), 4.6), squeeze=False)
    for ax, (column, label) in zip(axes[0], panels):
        for k, condition in enumerate(conditions):
            x, mean, half = condition.curve(column)
            colour, style = _style(condition.name, k)
            ax.plot(x, mean, color=colour, ls=style, lw=1.6, label=f"{condition.name} (n={len(condition.trials)})")
            band = np.isfinite(half)
            if band.any():
                ax.fill_between(x, mean - np.where(band, half, 0), mean + np.where(band, half, 0),
                                where=band, color=colour, alpha=0.18, lw=0)
        ax.set_xlabel("iterations")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0][-1].legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.suptitle(title + " (mean, 95 % band)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


_STUDY_COLOURS = {
    # duration: light to dark blue-green; size: oranges to reds; anchors dashed
    "T1K": "#9ecae1", "T2K": "#6baed6", "T5K": "#3182bd", "T10K": "#08519c", "T20K": "#08306b",
    "M1": "#fdae6b", "M2": "#fd8d3c", "M3": "#e6550d", "M4": "#a63603",
    "BL": "#000000", "NL": "#7f7f7f",
}
_OTHER_COLOURS = ("#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf", "#d62728")


def _style(name: str, index: int) -> tuple[str, str]:
    if name in _STUDY_COLOURS:
        return _STUDY_COLOURS[name], "--" if name in ("BL", "NL") else "-"
    return _OTHER_COLOURS[index % len(_OTHER_COLOURS)], "-"


def write_plots(out: Path, conditions: dict[str, Condition]) -> list[str]:
    made = []
    every = list(conditions.values())
    _plot(out / "targets.png", every, [("delivered", "targets collected")], "Targets collected")
    _plot(out / "knowledge.png", every, [("knowledge_pct", "Knowledge %")], "Knowledge%")
    made += ["targets.png", "knowledge.png"]
    panels = [("delivered", "targets collected"), ("knowledge_pct", "Knowledge %")]
    anchors = [conditions[n] for n in ("BL", "NL") if n in conditions]
    for filename, names, title in (
        ("finding1.png", DURATION_CONDITIONS, "Memory duration"),
        ("finding2.png", SIZE_CONDITIONS, "Memory size"),
    ):
        group = [conditions[n] for n in names if n in conditions]
        if group:
            _plot(out / filename, group + anchors, panels, title)
            made.append(filename)
    return made
