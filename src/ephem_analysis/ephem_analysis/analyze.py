"""``analyze``: a run folder of bags in, CSV tables, plots and a Markdown report out.

Usage::

    analyze RUN_DIR [--out OUT_DIR] [--jobs N]     # default OUT_DIR: RUN_DIR/analysis
    analyze --recover BAG [BAG ...]                # make bags of killed writers readable
    analyze --movie OUT.gif BAG                    # the trial as an animated GIF (MP4 with ffmpeg)

Every bag below ``RUN_DIR`` is read (found recursively; folders whose name
starts with a dot, such as the sweep's ``.partial``, are skipped), in any mix
of conditions and trials: a bag's condition and trial come from its
metadata. A bag that cannot be read is reported by name and skipped; the
others are analysed and the exit status is 1. Outputs in ``OUT_DIR``:

``trials/<condition>/<condition>_trialNN.csv``
    the trial's metrics rows (every 100 iterations; columns of
    :data:`ephem_analysis.metrics.COLUMNS`).
``conditions/<condition>.csv``
    per iteration: ``n`` (trials) and, for every metrics column, ``<col>_mean``
    and ``<col>_ci95`` (half-width of the 95 % confidence interval of the
    mean, Student's t with n - 1 degrees of freedom; empty when n < 2).
``reference_format/<condition>.csv`` and ``reference_format/<condition>/<condition>_Tr_<k>.csv``
    the condition's mean, and each trial (k = trial + 1), in the 35 columns
    of the KT-BT reference logs (:data:`REFERENCE_MAPPING` says what each
    column holds; columns ephem does not measure are left empty).
``summary.csv``
    per condition, mean and CI of the per-trial figures of the report.
``targets.png``, ``knowledge.png``
    targets collected and Knowledge% against iterations, one line per
    condition (mean) with its 95 % band; ``finding1.png`` / ``finding2.png``
    show the duration and size conditions with BL and NL.
``report.md``
    one table per finding of the study (BRIEF section 1) with a sentence
    saying whether the data supports it, and the rule used.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ephem_analysis.bag_reader import TrialResult, read_bag
from ephem_analysis.bag_writer import PARTIAL_FILE, BagError, recover_bag
from ephem_analysis.metrics import COLUMNS
from ephem_analysis.reference import REFERENCE_COLUMNS

DURATION_CONDITIONS = ("T1K", "T2K", "T5K", "T10K", "T20K")
SIZE_CONDITIONS = ("M1", "M2", "M3", "M4")
STUDY_ORDER = (*DURATION_CONDITIONS, *SIZE_CONDITIONS, "BL", "NL")
METRIC_COLUMNS = [c for c in COLUMNS if c != "iteration"]

# --------------------------------------------------------------------------
# statistics (no scipy): Student's t quantiles from the regularised incomplete beta


def _betacf(a: float, b: float, x: float) -> float:
    """Continued fraction of the incomplete beta function (Numerical Recipes, Lentz)."""
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 300):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-15:
            break
    return h


def _betainc(a: float, b: float, x: float) -> float:
    """Regularised incomplete beta I_x(a, b)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    log_front = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(log_front) * _betacf(a, b, x) / a
    return 1.0 - math.exp(log_front) * _betacf(b, a, 1.0 - x) / b


def t_cdf(t: float, df: float) -> float:
    """CDF of Student's t distribution with ``df`` (> 0, may be fractional) degrees of freedom."""
    tail = 0.5 * _betainc(df / 2.0, 0.5, df / (df + t * t))
    return 1.0 - tail if t > 0 else tail


_T_CACHE: dict[tuple[float, float], float] = {}


def t_quantile(p: float, df: float) -> float:
    """The ``p`` quantile (0.5 < p < 1) of Student's t, by bisection on :func:`t_cdf`."""
    key = (p, df)
    if key not in _T_CACHE:
        lo, hi = 0.0, 1.0
        while t_cdf(hi, df) < p:
            hi *= 2.0
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            if t_cdf(mid, df) < p:
                lo = mid
            else:
                hi = mid
        _T_CACHE[key] = 0.5 * (lo + hi)
    return _T_CACHE[key]


def mean_ci(values: Iterable[float], level: float = 0.95) -> tuple[float, float, int]:
    """(mean, CI half-width, n) of the finite values; half-width is NaN when n < 2."""
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    n = len(x)
    if n == 0:
        return math.nan, math.nan, 0
    mean = float(x.mean())
    if n < 2:
        return mean, math.nan, n
    sd = float(x.std(ddof=1))
    return mean, t_quantile(0.5 + level / 2, n - 1) * sd / math.sqrt(n), n


def welch(a: Sequence[float], b: Sequence[float], level: float = 0.95) -> tuple[float, float]:
    """(mean(a) - mean(b), CI half-width) by Welch's t; half-width NaN if a side has n < 2."""
    x = np.asarray([v for v in a if math.isfinite(v)], dtype=float)
    y = np.asarray([v for v in b if math.isfinite(v)], dtype=float)
    if len(x) == 0 or len(y) == 0:
        return math.nan, math.nan
    diff = float(x.mean() - y.mean())
    if len(x) < 2 or len(y) < 2:
        return diff, math.nan
    vx, vy = x.var(ddof=1) / len(x), y.var(ddof=1) / len(y)
    se = math.sqrt(vx + vy)
    if se == 0.0:
        return diff, 0.0
    df = (vx + vy) ** 2 / (vx**2 / (len(x) - 1) + vy**2 / (len(y) - 1))
    return diff, t_quantile(0.5 + level / 2, df) * se


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rank correlation (average ranks for ties); NaN if undefined."""
    if len(x) < 3:
        return math.nan

    def ranks(v: Sequence[float]) -> np.ndarray:
        v = np.asarray(v, dtype=float)
        order = np.argsort(v, kind="mergesort")
        r = np.empty(len(v))
        r[order] = np.arange(1, len(v) + 1)
        for value in np.unique(v):
            tied = v == value
            r[tied] = r[tied].mean()
        return r

    rx, ry = ranks(x), ranks(y)
    if rx.std() == 0 or ry.std() == 0:
        return math.nan
    return float(np.corrcoef(rx, ry)[0, 1])


# --------------------------------------------------------------------------
# finding bags and reading them


@dataclass
class Failure:
    path: Path
    message: str


def _looks_like_bag(path: Path, files: list[str]) -> bool:
    return "metadata.yaml" in files or PARTIAL_FILE in files or any(f.endswith((".mcap", ".db3")) for f in files)


def find_bags(run_dir: Path, exclude: Iterable[Path] = ()) -> list[Path]:
    """Every bag folder below ``run_dir`` (sorted), skipping dot-folders and ``exclude``."""
    excluded = {p.resolve() for p in exclude}
    bags: list[Path] = []
    for root, dirs, files in os.walk(run_dir):
        here = Path(root)
        if _looks_like_bag(here, files):
            bags.append(here)
            dirs[:] = []
            continue
        dirs[:] = sorted(d for d in dirs if not d.startswith(".") and (here / d).resolve() not in excluded)
    return sorted(bags)


def _read(path: str) -> TrialResult | Failure:
    try:
        return read_bag(path)
    except BagError as error:
        return Failure(Path(path), str(error))
    except Exception as error:  # noqa: BLE001  never lose the whole analysis to one bag
        return Failure(Path(path), f"{path}: unexpected error while reading: {type(error).__name__}: {error}")


def read_bags(
    paths: Sequence[Path], jobs: int = 1, progress: Callable[[int, int], None] | None = None
) -> tuple[list[TrialResult], list[Failure]]:
    results: list[TrialResult] = []
    failures: list[Failure] = []

    def take(outcome: TrialResult | Failure) -> None:
        (failures if isinstance(outcome, Failure) else results).append(outcome)  # type: ignore[arg-type]

    if jobs > 1 and len(paths) > 1:
        import multiprocessing

        with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = [pool.submit(_read, str(p)) for p in paths]
            for done, future in enumerate(as_completed(futures), start=1):
                take(future.result())
                if progress:
                    progress(done, len(paths))
    else:
        for done, path in enumerate(paths, start=1):
            take(_read(str(path)))
            if progress:
                progress(done, len(paths))
    results.sort(key=lambda r: (condition_sort_key(r.condition), r.trial, str(r.path)))
    failures.sort(key=lambda f: str(f.path))
    return results, failures


def condition_sort_key(name: str) -> tuple[int, str]:
    return (STUDY_ORDER.index(name), "") if name in STUDY_ORDER else (len(STUDY_ORDER), name)


# --------------------------------------------------------------------------
# per-trial figures and per-condition aggregation


@dataclass
class TrialFigures:
    initial_knowledge: float
    final_knowledge: float
    final_targets: float
    mean_targets: float  # targets collected, averaged over the rows of the trial
    t50: float  # first row iteration with >= 50 % of the targets delivered (NaN: never)
    t90: float
    queries: float
    responses: float
    grafted: float
    forgotten: float
    evicted: float


FIGURES = {
    "initial_knowledge": "Knowledge% at 0",
    "final_knowledge": "final Knowledge%",
    "final_targets": "final targets",
    "mean_targets": "mean targets",
    "t50": "50 % of targets at",
    "t90": "90 % of targets at",
    "queries": "queries",
    "responses": "responses",
    "grafted": "grafted",
    "forgotten": "forgotten",
    "evicted": "evicted",
}


def total_targets(spec: dict[str, Any]) -> int:
    counts = (spec.get("world") or {}).get("target_counts") or []
    return int(sum(counts))


def trial_figures(result: TrialResult) -> TrialFigures:
    rows = result.rows
    total = total_targets(result.spec)

    def first_at(fraction: float) -> float:
        if total <= 0:
            return math.nan
        for row in rows:
            if row["delivered"] >= fraction * total - 1e-9:
                return float(row["iteration"])
        return math.nan

    last = rows[-1]
    return TrialFigures(
        initial_knowledge=float(rows[0]["knowledge_pct"]),
        final_knowledge=float(last["knowledge_pct"]),
        final_targets=float(last["delivered"]),
        mean_targets=float(np.mean([row["delivered"] for row in rows])),
        t50=first_at(0.5),
        t90=first_at(0.9),
        queries=float(last["queries_sent"]),
        responses=float(last["responses_sent"]),
        grafted=float(last["grafted"]),
        forgotten=float(last["forgotten"]),
        evicted=float(last["evicted"]),
    )


@dataclass
class Condition:
    name: str
    trials: list[TrialResult]
    figures: list[TrialFigures] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    series: dict[str, list[list[float]]] = field(default_factory=dict)  # column -> per iteration, trial values

    def __post_init__(self) -> None:
        self.figures = [trial_figures(t) for t in self.trials]
        by_iteration: dict[int, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
        for trial in self.trials:
            for row in trial.rows:
                cell = by_iteration[int(row["iteration"])]
                for column in METRIC_COLUMNS:
                    cell[column].append(float(row[column]))
        self.iterations = sorted(by_iteration)
        self.series = {c: [by_iteration[i][c] for i in self.iterations] for c in METRIC_COLUMNS}

    @property
    def spec(self) -> dict[str, Any]:
        return self.trials[0].spec

    def values(self, figure: str) -> list[float]:
        return [getattr(f, figure) for f in self.figures]

    def stat(self, figure: str) -> tuple[float, float, int]:
        return mean_ci(self.values(figure))

    def curve(self, column: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(iterations, mean, CI half-width) of a metrics column."""
        stats = [mean_ci(v) for v in self.series[column]]
        return (
            np.asarray(self.iterations, dtype=float),
            np.asarray([s[0] for s in stats]),
            np.asarray([s[1] for s in stats]),
        )


def group_conditions(results: Sequence[TrialResult]) -> tuple[dict[str, Condition], list[Failure], list[str]]:
    """Conditions of the complete, distinct trials; duplicates fail, incomplete trials are noted."""
    seen: dict[tuple[str, int], TrialResult] = {}
    failures: list[Failure] = []
    notes: list[str] = []
    grouped: dict[str, list[TrialResult]] = defaultdict(list)
    for result in results:
        key = (result.condition, result.trial)
        if key in seen:
            failures.append(Failure(result.path, f"{result.path}: duplicate of {seen[key].path} "
                                                 f"(condition {key[0]}, trial {key[1]}): skipped"))
            continue
        seen[key] = result
        if not result.complete:
            notes.append(f"{result.path}: incomplete ({result.steps} of {result.spec.get('iterations')} steps, "
                         "a recovered bag?): its per-trial CSV is written, it is left out of the condition statistics")
            continue
        grouped[result.condition].append(result)
    ordered = sorted(grouped.items(), key=lambda kv: condition_sort_key(kv[0]))
    conditions = {name: Condition(name, trials) for name, trials in ordered}
    for name, condition in conditions.items():
        lengths = {int(t.spec.get("iterations", 0)) for t in condition.trials}
        if len(lengths) > 1:
            notes.append(f"condition {name} mixes trials of different lengths ({sorted(lengths)} iterations)")
    return conditions, failures, notes


# --------------------------------------------------------------------------
# CSV outputs


def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        if not math.isfinite(value):
            return ""
        return str(int(value)) if value.is_integer() and abs(value) < 1e15 else f"{value:.6g}"
    return str(value)


def _write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        for row in rows:
            writer.writerow([_fmt(v) for v in row])


def write_trial_csv(path: Path, result: TrialResult) -> None:
    _write_csv(path, COLUMNS, ([row[c] for c in COLUMNS] for row in result.rows))


def write_condition_csv(path: Path, condition: Condition) -> None:
    header = ["iteration", "n"] + [f"{c}_{s}" for c in METRIC_COLUMNS for s in ("mean", "ci95")]
    rows = []
    for k, iteration in enumerate(condition.iterations):
        row: list[Any] = [iteration, len(condition.series[METRIC_COLUMNS[0]][k])]
        for column in METRIC_COLUMNS:
            mean, half, _ = mean_ci(condition.series[column][k])
            row += [mean, half]
        rows.append(row)
    _write_csv(path, header, rows)


# What each reference-log column holds in ours: a metrics column, "carrying"
# (robots carrying a target, from /world/state), or None (not measured: empty).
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
}
for _name in REFERENCE_COLUMNS[24:]:
    REFERENCE_MAPPING[_name.strip()] = None  # colour-combination counts: not tracked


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
        _write_csv(out / condition.name / f"{condition.name}_Tr_{trial.trial + 1}.csv", REFERENCE_COLUMNS, rows)
        for row in rows:
            by_iteration[row[0]].append(row)  # type: ignore[index]
    mean_rows = []
    for iteration in sorted(by_iteration):
        rows = by_iteration[iteration]
        mean_row: list[float | None] = []
        for j in range(len(REFERENCE_COLUMNS)):
            values = [r[j] for r in rows if r[j] is not None]
            mean_row.append(float(np.mean(values)) if values else None)
        mean_rows.append(mean_row)
    _write_csv(out / f"{condition.name}.csv", REFERENCE_COLUMNS, mean_rows)


def write_summary_csv(path: Path, conditions: dict[str, Condition]) -> None:
    header = ["condition", "trials"] + [f"{f}_{s}" for f in FIGURES for s in ("mean", "ci95", "n")]
    rows = []
    for condition in conditions.values():
        row: list[Any] = [condition.name, len(condition.trials)]
        for figure in FIGURES:
            row += list(condition.stat(figure))
        rows.append(row)
    _write_csv(path, header, rows)


# --------------------------------------------------------------------------
# plots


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


# --------------------------------------------------------------------------
# findings


@dataclass
class Finding:
    number: int
    claim: str
    rule: str
    verdict: str  # supported / partly supported / not supported / not tested
    sentence: str
    table: list[list[str]]
    header: list[str]
    details: list[str] = field(default_factory=list)


def _pm(mean: float, half: float, digits: int = 1) -> str:
    if not math.isfinite(mean):
        return "–"
    text = f"{mean:.{digits}f}"
    return text + (f" ± {half:.{digits}f}" if math.isfinite(half) else "")


def _time(condition: Condition, figure: str) -> str:
    values = condition.values(figure)
    mean, half, n = mean_ci(values)
    if n == 0:
        return f"not reached (0/{len(values)})"
    text = _pm(mean, half, 0)
    return text if n == len(values) else f"{text} ({n}/{len(values)} reached)"


TABLE_HEADER = ["condition", "trials", "Knowledge% at 0", "final Knowledge%", "final targets",
                "mean targets", "50 % of targets at", "90 % of targets at", "queries / responses"]


def _table_row(condition: Condition, extra: Sequence[str] = ()) -> list[str]:
    return [
        condition.name,
        str(len(condition.trials)),
        _pm(*condition.stat("initial_knowledge")[:2]),
        _pm(*condition.stat("final_knowledge")[:2]),
        _pm(*condition.stat("final_targets")[:2]),
        _pm(*condition.stat("mean_targets")[:2]),
        _time(condition, "t50"),
        _time(condition, "t90"),
        f"{condition.stat('queries')[0]:.0f} / {condition.stat('responses')[0]:.0f}",
        *extra,
    ]


def _significant(diff: float, half: float) -> bool:
    return math.isfinite(diff) and math.isfinite(half) and abs(diff) > half


def _verdict(passed: Sequence[bool]) -> str:
    if all(passed):
        return "supported"
    return "partly supported" if any(passed) else "not supported"


def finding_duration(conditions: dict[str, Condition]) -> Finding:
    claim = "The longer the memory duration, the higher Knowledge% and targets collected."
    rule = ("For each of final Knowledge% and mean targets collected (the targets-collected curve averaged over "
            "the trial, i.e. the area under it: higher when collecting faster): Spearman's rank correlation "
            "between memory duration and the per-trial value is >= 0.5, and the longest duration beats the "
            "shortest (Welch 95 % CI of the difference of means excludes 0). Supported if both metrics pass, "
            "partly if one does.")
    group = sorted((conditions[n] for n in DURATION_CONDITIONS if n in conditions),
                   key=lambda c: c.spec["brain"]["memory_duration"])
    rows = [_table_row(c, [str(c.spec["brain"]["memory_duration"])]) for c in group]
    header = TABLE_HEADER + ["memory duration"]
    if len(group) < 2:
        return Finding(1, claim, rule, "not tested",
                       f"It needs at least two of {', '.join(DURATION_CONDITIONS)}, the run has "
                       f"{', '.join(c.name for c in group) or 'none'}.", rows, header)
    passed, details = [], []
    for figure, label in (("final_knowledge", "final Knowledge%"), ("mean_targets", "mean targets")):
        x = [c.spec["brain"]["memory_duration"] for c in group for _ in c.figures]
        y = [v for c in group for v in c.values(figure)]
        rho = spearman(x, y)
        diff, half = welch(group[-1].values(figure), group[0].values(figure))
        ok = math.isfinite(rho) and rho >= 0.5 and diff > 0 and _significant(diff, half)
        passed.append(ok)
        details.append(f"{label}: Spearman ρ = {rho:.2f}; {group[-1].name} − {group[0].name} = "
                       f"{_pm(diff, half, 2)} → {'passes' if ok else 'fails'}")
    verdict = _verdict(passed)
    sentence = {
        "supported": "The data supports finding 1: longer memory gives both more knowledge and faster collection.",
        "partly supported": "The data partly supports finding 1: only "
        + ("Knowledge%" if passed[0] else "targets collected") + " rises clearly with memory duration.",
        "not supported": "The data does not support finding 1: neither Knowledge% nor targets collected rise "
        "clearly with memory duration.",
    }[verdict]
    return Finding(1, claim, rule, verdict, sentence, rows, header, details)


def finding_size(conditions: dict[str, Condition]) -> Finding:
    claim = "Memory size changes little, except when it is too small (M1)."
    rule = ("For each of final Knowledge% and mean targets collected: (a) among sizes >= 2 (M2, M3, M4) the "
            "spread of the condition means (max − min) is at most 10 % of the largest mean, and (b) M1 is "
            "below M2 (Welch 95 % CI of M2 − M1 excludes 0 and is positive). Supported if both hold for both "
            "metrics, partly if they hold for one.")
    group = sorted((conditions[n] for n in SIZE_CONDITIONS if n in conditions),
                   key=lambda c: c.spec["brain"]["memory_size"])
    rows = [_table_row(c, [str(c.spec["brain"]["memory_size"])]) for c in group]
    header = TABLE_HEADER + ["memory size"]
    names = {c.name for c in group}
    if "M1" not in names or "M2" not in names or len(group) < 3:
        return Finding(2, claim, rule, "not tested",
                       f"It needs M1, M2 and at least one of M3, M4; the run has "
                       f"{', '.join(sorted(names)) or 'none'}.", rows, header)
    m1 = conditions["M1"]
    rest = [c for c in group if c.name != "M1"]
    passed, details = [], []
    for figure, label in (("final_knowledge", "final Knowledge%"), ("mean_targets", "mean targets")):
        means = [c.stat(figure)[0] for c in rest]
        spread = max(means) - min(means)
        little = spread <= 0.10 * max(abs(m) for m in means)
        diff, half = welch(conditions["M2"].values(figure), m1.values(figure))
        small_hurts = diff > 0 and _significant(diff, half)
        passed.append(little and small_hurts)
        details.append(f"{label}: spread over {', '.join(c.name for c in rest)} = {spread:.2f} "
                       f"({'≤' if little else '>'} 10 % of {max(means):.2f}); M2 − M1 = {_pm(diff, half, 2)} "
                       f"→ {'passes' if little and small_hurts else 'fails'}")
    verdict = _verdict(passed)
    sentence = {
        "supported": "The data supports finding 2: memory size matters little from 2 subtrees on, and a size of 1 "
        "clearly hurts.",
        "partly supported": "The data partly supports finding 2: it holds for "
        + ("Knowledge%" if passed[0] else "targets collected") + " only.",
        "not supported": "The data does not support finding 2 (see the checks below).",
    }[verdict]
    return Finding(2, claim, rule, verdict, sentence, rows, header, details)


def finding_baseline(conditions: dict[str, Condition]) -> Finding:
    claim = "Sharing strives towards the baseline BL."
    rule = ("For every sharing condition (all but BL and NL, with brain.sharing true): (a) its Knowledge% rises "
            "during the trial (95 % CI of the per-trial final − initial Knowledge% is above 0), and (b) if NL is in "
            "the run, it collects targets faster than NL (Welch 95 % CI of the difference of mean targets above 0). "
            "Supported if every sharing condition passes, partly if some do. The table's last two columns say how "
            "much of the gap to BL each condition closes: Knowledge% (final − initial) / (BL − initial), targets "
            "(X − NL) / (BL − NL), in %.")
    bl, nl = conditions.get("BL"), conditions.get("NL")
    sharing = [c for c in conditions.values()
               if c.name not in ("BL", "NL") and c.spec.get("brain", {}).get("sharing", True)]
    header = TABLE_HEADER + ["Knowledge gap closed", "targets gap closed"]
    rows = []
    bl_know = bl.stat("final_knowledge")[0] if bl else math.nan
    bl_targets = bl.stat("mean_targets")[0] if bl else math.nan
    nl_targets = nl.stat("mean_targets")[0] if nl else math.nan
    for c in ([bl] if bl else []) + sharing + ([nl] if nl else []):
        initial = c.stat("initial_knowledge")[0]
        gain = c.stat("final_knowledge")[0] - initial
        room = bl_know - initial
        know_closed = f"{100 * gain / room:.0f} %" if bl and c is not bl and room > 0 else "–"
        span = bl_targets - nl_targets
        targets_closed = (f"{100 * (c.stat('mean_targets')[0] - nl_targets) / span:.0f} %"
                          if bl and nl and c not in (bl, nl) and span > 0 else "–")
        rows.append(_table_row(c, [know_closed, targets_closed]))
    if bl is None or not sharing:
        return Finding(3, claim, rule, "not tested",
                       "It needs BL and at least one sharing condition.", rows, header)
    passed, details = [], []
    for c in sharing:
        rises = [f.final_knowledge - f.initial_knowledge for f in c.figures]
        mean, half, _ = mean_ci(rises)
        ok_a = mean > 0 and _significant(mean, half)
        text = f"{c.name}: Knowledge% rises by {_pm(mean, half, 2)}"
        ok_b = True
        if nl is not None:
            diff, dhalf = welch(c.values("mean_targets"), nl.values("mean_targets"))
            ok_b = diff > 0 and _significant(diff, dhalf)
            text += f"; mean targets − NL = {_pm(diff, dhalf, 2)}"
        passed.append(ok_a and ok_b)
        details.append(text + f" → {'passes' if ok_a and ok_b else 'fails'}")
    verdict = _verdict(passed)
    sentence = {
        "supported": "The data supports finding 3: every sharing condition moves towards the baseline"
        + (" and beats the no-sharing floor NL." if nl else "."),
        "partly supported": "The data partly supports finding 3: "
        + ", ".join(c.name for c, ok in zip(sharing, passed) if ok) + " move towards the baseline, "
        + ", ".join(c.name for c, ok in zip(sharing, passed) if not ok) + " do not.",
        "not supported": "The data does not support finding 3: no sharing condition moves clearly towards BL.",
    }[verdict]
    return Finding(3, claim, rule, verdict, sentence, rows, header, details)


# --------------------------------------------------------------------------
# report


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines


def write_report(
    path: Path,
    run_dir: Path,
    conditions: dict[str, Condition],
    results: Sequence[TrialResult],
    failures: Sequence[Failure],
    notes: Sequence[str],
    plots: Sequence[str],
    findings: Sequence[Finding],
) -> None:
    versions = sorted({str(r.info.get("version", "?")) for r in results})
    lines = [
        "# ephem run report",
        "",
        f"Run folder `{run_dir}`: {len(results)} bag(s) read, {len(failures)} failed; "
        f"generated {time.strftime('%Y-%m-%d %H:%M:%S')}.",
        f"Software: {'; '.join(versions)}.",
        "",
        "Every value is the mean over trials ± the half-width of its 95 % confidence interval (Student's t, "
        "n − 1 degrees of freedom; no ± with one trial). Times to 50 % and 90 % of the targets are the first "
        "sampled iteration (every 100) at which that many were delivered, averaged over the trials that reached "
        "it. *Mean targets* is the targets-collected curve averaged over the trial (higher = faster).",
        "",
        "## Conditions",
        "",
    ]
    header = ["condition", "trials", "iterations", "robots", "memory duration", "memory size", "sharing"]
    rows = []
    for c in conditions.values():
        brain = c.spec.get("brain", {})
        kinds = c.spec.get("kinds", "")
        robots = ", ".join(f"{kinds.count(k)} {k}" for k in "IMRGYB" if kinds.count(k))
        rows.append([c.name, str(len(c.trials)), str(c.spec.get("iterations")), robots,
                     str(brain.get("memory_duration")), str(brain.get("memory_size")), str(brain.get("sharing"))])
    lines += _md_table(header, rows) + [""]
    if plots:
        lines += [f"![{name}]({name})" for name in plots] + [""]
    for finding in findings:
        lines += [f"## Finding {finding.number}: {finding.claim}", ""]
        lines += _md_table(finding.header, finding.table) + [""]
        lines += [f"**{finding.verdict.capitalize()}.** {finding.sentence}", ""]
        lines += [f"Rule: {finding.rule}", ""]
        lines += [f"- {d}" for d in finding.details] + ([""] if finding.details else [])
    if failures or notes:
        lines += ["## Bags not used", ""]
        lines += [f"- {f.message}" for f in failures] + [f"- {n}" for n in notes] + [""]
    lines += [
        "## Outputs",
        "",
        "- `trials/<condition>/<condition>_trialNN.csv`: each trial's metrics every 100 iterations.",
        "- `conditions/<condition>.csv`: per iteration, `n` and `<column>_mean`, `<column>_ci95` of every column.",
        "- `reference_format/`: the same data in the KT-BT reference logs' 35 columns (per trial and condition "
        "mean); columns ephem does not measure are empty (`Cur. Lrn Req.`, `Cur. Teach Resp.`, "
        "`Cur. RandomWalk States`, the `Known St.` combinations); "
        "`Cur. Target Carry States` comes from `/world/state` (the state after iteration i + 1); "
        "`Cum. Teach. Resp.` counts every response sent.",
        "- `summary.csv`: the per-trial figures above, mean, CI and n per condition.",
        "",
    ]
    path.write_text("\n".join(lines), encoding="utf-8")


# --------------------------------------------------------------------------
# driver


@dataclass
class Analysis:
    out_dir: Path
    results: list[TrialResult]
    failures: list[Failure]
    notes: list[str]
    conditions: dict[str, Condition]
    findings: list[Finding]


def _stderr_progress(label: str) -> Callable[[int, int], None]:
    state = {"last": 0.0}

    def report(done: int, total: int) -> None:
        now = time.monotonic()
        if done == total or now - state["last"] >= 2.0:
            state["last"] = now
            print(f"[analyze] {label} {done}/{total}", file=sys.stderr, flush=True)

    return report


def analyze_run(run_dir: str | Path, out_dir: str | Path | None = None, jobs: int = 1,
                quiet: bool = False) -> Analysis:
    """Analyse every bag below ``run_dir`` and write the outputs to ``out_dir`` (see the module doc).

    Raises :class:`BagError` only when no bag at all can be analysed.
    """
    run_dir = Path(run_dir)
    out = Path(out_dir) if out_dir is not None else run_dir / "analysis"
    if not run_dir.is_dir():
        raise BagError(f"{run_dir}: no such run folder")
    try:  # before reading anything: an unusable output folder is a user error, said at once
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise BagError(f"{out}: cannot create the output folder ({error.strerror or error})") from None
    bags = find_bags(run_dir, exclude=[out])
    if not bags:
        raise BagError(f"{run_dir}: no bags found (looked for folders with metadata.yaml, .mcap or .db3)")
    results, failures = read_bags(bags, jobs, None if quiet else _stderr_progress("bags read"))
    conditions, duplicates, notes = group_conditions(results)
    failures = failures + duplicates
    if not results:
        raise BagError(f"{run_dir}: none of the {len(bags)} bag(s) could be read:\n  "
                       + "\n  ".join(f.message for f in failures))
    duplicate_paths = {f.path for f in duplicates}
    for result in results:
        if result.path not in duplicate_paths:
            write_trial_csv(out / "trials" / result.condition / f"{result.name}.csv", result)
    for condition in conditions.values():
        write_condition_csv(out / "conditions" / f"{condition.name}.csv", condition)
        write_reference_format(out / "reference_format", condition)
    plots: list[str] = []
    findings: list[Finding] = []
    if conditions:
        write_summary_csv(out / "summary.csv", conditions)
        plots = write_plots(out, conditions)
        findings = [finding_duration(conditions), finding_size(conditions), finding_baseline(conditions)]
    write_report(out / "report.md", run_dir, conditions, results, failures, notes, plots, findings)
    return Analysis(out, results, failures, notes, conditions, findings)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="analyze",
        description="Analyse a run folder of ephem bags: per-trial and per-condition CSV (also in the KT-BT "
        "reference logs' columns), plots of targets collected and Knowledge% with 95% bands, and report.md "
        "with a table and a verdict per finding of the study. Or, with --recover, make bags of killed "
        "writers readable.",
        epilog="Exit status: 0 all bags analysed, 1 some bags failed (named on stderr; the rest analysed), "
        "2 nothing to analyse or bad arguments.",
    )
    parser.add_argument("run_dir", nargs="?", type=Path, help="folder holding the bags (searched recursively)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: RUN_DIR/analysis)")
    parser.add_argument("--jobs", type=int, default=1, help="bags read in parallel (default 1)")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    parser.add_argument("--recover", nargs="+", type=Path, metavar="BAG",
                        help="rebuild each BAG left unfinished by a killed writer (keeps the original storage "
                        "file as <file>.killed) and exit")
    parser.add_argument("--movie", type=Path, metavar="OUT.gif",
                        help="instead of the analysis, render the bag RUN_DIR (or the one bag below it) to an "
                        "animated GIF, or an MP4 when ffmpeg is installed: the arena with the curves beside it")
    parser.add_argument("--movie-fps", type=float, default=10.0, help="frames per second of the movie (default 10)")
    parser.add_argument("--movie-frames", type=int, default=None,
                        help="at most this many frames, evenly spread (default: every /world/state)")
    return parser


def movie_main(args: argparse.Namespace) -> int:
    """``analyze --movie OUT BAG``: see :mod:`ephem_analysis.movie`."""
    from ephem_analysis.movie import MovieError, render_movie, stderr_progress

    source = args.run_dir
    bags = find_bags(source) if source.is_dir() else []
    if len(bags) != 1:
        found = f"{len(bags)} bags" if bags else "no bag"
        print(f"analyze: --movie needs one bag, and {source} holds {found}; give the bag's folder", file=sys.stderr)
        return 2
    try:
        result = render_movie(bags[0], args.movie, fps=args.movie_fps, max_frames=args.movie_frames,
                              progress=None if args.quiet else stderr_progress("movie"))
    except (MovieError, BagError) as error:
        print(f"analyze: {error}", file=sys.stderr)
        return 2
    print(f"{result.path}: {result.frames} frames, {result.seconds:.1f} s, {result.bytes / 1e6:.2f} MB")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.recover:
        status = 0
        for bag in args.recover:
            try:
                result = recover_bag(bag)
            except BagError as error:
                print(f"analyze: {error}", file=sys.stderr)
                status = 1
                continue
            if result.recovered:
                print(f"{bag}: recovered {result.message_count} messages through step {result.last_step} "
                      f"(original kept as {result.backup.name if result.backup else '-'})")
            else:
                print(f"{bag}: already complete, left as it is")
        return status
    if args.run_dir is None:
        parser.error("RUN_DIR is required (or --recover BAG)")
    if args.movie is not None:
        return movie_main(args)
    if args.jobs < 1:
        parser.error("--jobs must be >= 1")
    try:
        analysis = analyze_run(args.run_dir, args.out, jobs=args.jobs, quiet=args.quiet)
    except BagError as error:
        print(f"analyze: {error}", file=sys.stderr)
        return 2
    for failure in analysis.failures:
        print(f"analyze: FAILED {failure.message}", file=sys.stderr)
    for note in analysis.notes:
        print(f"analyze: note: {note}", file=sys.stderr)
    if not args.quiet:
        print(f"[analyze] {len(analysis.results)} bag(s) analysed, {len(analysis.failures)} failed; "
              f"report: {analysis.out_dir / 'report.md'}", file=sys.stderr)
        for finding in analysis.findings:
            print(f"[analyze] finding {finding.number}: {finding.verdict}", file=sys.stderr)
    return 1 if analysis.failures else 0


def entry_point() -> None:
    """Console script ``analyze``."""
    from ephem_core.cli import run_main

    run_main(main)


if __name__ == "__main__":
    entry_point()
