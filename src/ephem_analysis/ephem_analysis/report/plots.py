"""The report's figures: targets collected and Knowledge% against iterations, a line per condition.

Each line is the mean over the condition's trials with a band around it:
the 95 % confidence interval of the mean (Student t) from
:data:`MIN_T_BAND` trials on, and the min–max of the trials below that
(a t-interval of two trials is wider than the data can be, and says little).
Bands are clipped to what the quantity can be: 0 to the trial's total
targets, 0 to 100 %. Colours are Paul Tol's colour-blind-safe "muted"
palette, ordered so that neighbouring conditions differ in hue; a condition
whose settings equal an earlier one's (M4 and T20K of the study) is drawn
dotted on top of it and says so in the legend. The top axis is simulated
seconds (iteration × the trials' ``world.dt``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ephem_analysis.aggregate import Condition, identical_settings, total_targets
from ephem_analysis.bags import dt_ns_of
from ephem_analysis.study import DURATION_CONDITIONS, SIZE_CONDITIONS

__all__ = ["MIN_T_BAND", "Band", "band", "seconds_per_iteration", "style", "write_plots"]

MIN_T_BAND = 3  # fewer trials than this: the band is their min–max, not a t-interval

# Paul Tol's "muted" scheme (colour-blind safe), black and grey for the anchors BL and NL.
_MUTED = ("#332288", "#DDCC77", "#44AA99", "#CC6677", "#88CCEE", "#999933", "#AA4499", "#117733", "#882255")
_STUDY_STYLES = {
    # adjacent conditions get distant hues; durations solid, sizes dash-dot, anchors dashed
    "T1K": ("#332288", "-"), "T2K": ("#DDCC77", "-"), "T5K": ("#44AA99", "-"), "T10K": ("#CC6677", "-"),
    "T20K": ("#88CCEE", "-"),
    "M1": ("#999933", "-."), "M2": ("#AA4499", "-."), "M3": ("#117733", "-."), "M4": ("#882255", "-."),
    "BL": ("#000000", "--"), "NL": ("#888888", "--"),
}


def style(name: str, index: int) -> tuple[str, str]:
    """(colour, line style) of a condition; conditions outside the study take the palette in turn."""
    if name in _STUDY_STYLES:
        return _STUDY_STYLES[name]
    return _MUTED[index % len(_MUTED)], "-"


@dataclass
class Band:
    x: np.ndarray  # iterations
    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray
    kind: str  # "t95" or "min-max"


def _limits(condition: Condition, column: str) -> tuple[float, float]:
    if column == "knowledge_pct":
        return 0.0, 100.0
    if column.startswith("delivered"):
        total = total_targets(condition.spec)
        return 0.0, float(total) if total > 0 else math.inf
    return 0.0, math.inf  # every other metric is a count


def band(condition: Condition, column: str) -> Band:
    """The mean curve of ``column`` and its band (see the module doc), clipped to the column's range."""
    x, mean, half = condition.curve(column)
    if len(condition.trials) >= MIN_T_BAND:
        half = np.where(np.isfinite(half), half, 0.0)
        low, high, kind = mean - half, mean + half, "t95"
    else:
        values = condition.series[column]
        low = np.asarray([min(v) for v in values], dtype=float)
        high = np.asarray([max(v) for v in values], dtype=float)
        kind = "min-max"
    lower, upper = _limits(condition, column)
    return Band(x, mean, np.clip(low, lower, upper), np.clip(high, lower, upper), kind)


def seconds_per_iteration(conditions: Sequence[Condition]) -> float | None:
    """The trials' common ``world.dt`` in seconds, or None if they differ (then no seconds axis)."""
    dts = {dt_ns_of(t.spec) for c in conditions for t in c.trials}
    return dts.pop() / 1e9 if len(dts) == 1 else None


def _label(condition: Condition, twins: dict[str, str]) -> str:
    n = len(condition.trials)
    text = f"{condition.name} (n={n}{', min–max' if 1 < n < MIN_T_BAND else ''})"
    if condition.name in twins:
        text += f" ≡ {twins[condition.name]}: same settings"
    return text


def _title(title: str, conditions: Sequence[Condition]) -> str:
    small = [len(c.trials) < MIN_T_BAND for c in conditions]
    if all(len(c.trials) == 1 for c in conditions):
        return f"{title} (one trial each, no band)"
    if all(small):
        return f"{title} (mean, band: min–max of the trials, n < {MIN_T_BAND})"
    if any(small):
        return f"{title} (mean, 95 % band; min–max where n < {MIN_T_BAND})"
    return f"{title} (mean, 95 % band)"


def _plot(path: Path, conditions: Sequence[Condition], panels: Sequence[tuple[str, str]], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    twins = identical_settings(conditions)
    dt = seconds_per_iteration(conditions)
    fig, axes = plt.subplots(1, len(panels), figsize=(6.5 * len(panels), 4.8), squeeze=False)
    for ax, (column, label) in zip(axes[0], panels, strict=True):
        for k, condition in enumerate(conditions):
            curve = band(condition, column)
            colour, line = style(condition.name, k)
            twin = condition.name in twins
            ax.plot(curve.x, curve.mean, color=colour, ls=":" if twin else line, lw=2.2 if twin else 1.6,
                    label=_label(condition, twins), zorder=3 if twin else 2)
            if np.any(curve.high > curve.low):
                ax.fill_between(curve.x, curve.low, curve.high, color=colour, alpha=0.18, lw=0)
        upper = max(_limits(c, column)[1] for c in conditions)
        top = ax.get_ylim()[1]  # autoscaled to the data: a short run's curves stay readable
        ax.set_ylim(0, min(top, upper * 1.03) if math.isfinite(upper) else top)
        ax.set_xlabel("iterations")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if dt is not None:
            seconds = ax.secondary_xaxis("top", functions=(lambda i, dt=dt: i * dt, lambda s, dt=dt: s / dt))
            seconds.set_xlabel(f"simulated time (s; dt = {dt:g} s)")
    axes[0][-1].legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.suptitle(_title(title, conditions))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def write_plots(out: Path, conditions: dict[str, Condition]) -> list[str]:
    """targets.png and knowledge.png of every condition, finding1/2.png of the study's groups; the names written."""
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
