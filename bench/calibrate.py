"""Compare ephem's default model with the KT-BT reference simulator's logs: fidelity without fitting.

Runs ephem's versions of the two reference configurations of
``config/calibration.yaml`` (``EL_25_25``: 25 I + 25 M, memory 20000 /
size 2; ``NL``: 10 R, 10 G, 10 Y, 10 B robots, targets 45/18/19/18, no
learning) with the in-process engine and the model's defaults (the
reference's mechanisms and numbers, KTBT-MECHANISMS.md; nothing fitted),
reads the reference logs from the grid ephem ships
(``data/reference/ktbt/grid.csv.gz``) and prints, per figure, ours beside the
reference with the verdict. A figure passes when our mean is within +-15 %
of the reference mean, or inside the reference's trial-to-trial 95 %
interval (mean +- t sd) where that is wider:

* iterations to 50 %, 90 % and 100 % of the targets collected (a reference
  figure some trial never reached is information only),
* Knowledge% at 1k, 2k, 5k and 10k iterations,
* cumulative queries and responses by iteration 12700 (the end of the
  shortest reference EL trial),
* the open-query count (``Cur. Lrn Req.``), as its mean over iterations
  100-10000.

It writes ``docs/calibration/calibration.png``: targets collected (%),
Knowledge% and open queries vs iterations, ours (mean, 95 % band) beside the
reference (mean, 95 % band).

Usage (after ``source scripts/env.sh``)::

    python bench/calibrate.py                          # 10 trials each, 2 workers, table + plot
    python bench/calibrate.py --conditions EL_25_25    # one configuration
    python bench/calibrate.py --set brain.answers=any_knower --no-plot

``--set`` overrides a default (as if written in ``config/defaults.yaml``)
through a temporary experiment file, for comparing models (never to fit one).
Exit status 0 when every goal figure passes, 1 otherwise.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
for _pkg in ("ephem_core", "ephem_agent", "ephem_world", "ephem_analysis", "ephem_bringup"):
    _path = str(ROOT / "src" / _pkg)
    if _path not in sys.path:
        sys.path.insert(0, _path)

from ephem_core import topics  # noqa: E402
from ephem_core.messages import DELIVERY  # noqa: E402
from ephem_analysis.metrics import MetricsAccumulator  # noqa: E402
from ephem_analysis.reference import ReferenceTrial, load_grid  # noqa: E402
from ephem_bringup.engine import run_trial  # noqa: E402
from ephem_core.config import load_experiment  # noqa: E402

CONFIG = ROOT / "config" / "calibration.yaml"
GRID = ROOT / "data" / "reference" / "ktbt" / "grid.csv.gz"  # bench/reference_grid.py wrote it
PLOT = ROOT / "docs" / "calibration" / "calibration.png"
REFERENCE_TARGETS = {"EL_25_25": 100, "NL": 100}  # from the folder names: 25/25/25/25 and 45/18/19/18
TOLERANCE = 0.15
FRACTIONS = (0.5, 0.9, 1.0)  # of the targets: collection times
KNOWLEDGE_AT = (1000, 2000, 5000, 10000)
OPEN_QUERIES_OVER = (100, 10000)  # the open-query count's mean over these iterations
KEEP = ("iteration", "delivered", "knowledge_pct", "queries_sent", "responses_sent", "grafted", "open_queries")
# Iterations (per configuration) every report run covers at least, so every
# figure and the plot's range exist: EL's knowledge at 10k and its traffic at
# the shortest reference trial's end (12700); NL's reference 90 % + 25 %.
REPORT_ITERATIONS = {"EL_25_25": 15000, "NL": 100000}
MIN_ITERATIONS = 12700  # a trial stops early (all collected) only after the figures' last iteration
TRAFFIC_AT = {"EL_25_25": 12700}  # every reference EL trial has reached this row


# ---------------------------------------------------------------------------
# reference logs


def parse_reference(trials: list[ReferenceTrial]) -> list[dict[str, np.ndarray]]:
    """Trials of a reference data set as arrays.

    Keys: iteration, delivered (all colours), knowledge_pct (from the ``Cur.
    Known St.`` columns), queries_sent (``Cum. Lrn. Req.``), responses_sent
    (``Cum. Teach. Resp.``), open_queries (``Cur. Lrn Req.``).
    """
    return [
        {
            "iteration": t.iteration,
            "delivered": t.delivered,
            "knowledge_pct": t.knowledge_pct,
            "queries_sent": t.column("Cum. Lrn. Req."),
            "responses_sent": t.column("Cum. Teach. Resp."),
            "open_queries": t.column("Cur. Lrn Req."),
        }
        for t in trials
    ]


# ---------------------------------------------------------------------------
# our trials


class _Stop(Exception):
    pass


@dataclass
class _StopSink:
    """Feeds its own metrics accumulator and ends the trial early.

    The engine hands every recorded message to its sinks; this sink rebuilds
    the metrics rows from them (the same accumulator the engine uses) so the
    trial can be cut short: at the start of step k (k a multiple of 100, all
    messages of steps < k seen), once ``delivered >= stop_at`` and
    ``k >= min_iterations``.
    """

    metrics: MetricsAccumulator
    stop_at: int
    min_iterations: int
    delivered: int = 0
    asked: dict[tuple[str, int], int] = field(default_factory=dict)  # (asker, query id) -> first announced

    def open_queries(self, iterations: list[float], window: int) -> list[float]:
        """Robots with a query window open after each row's iterations (the reference's Cur. Lrn Req.)."""
        starts = np.sort(np.fromiter(self.asked.values(), dtype=float, count=len(self.asked)))
        last = np.asarray(iterations, dtype=float) - 1.0  # row i describes the swarm after step i - 1
        return (np.searchsorted(starts, last, side="right") - np.searchsorted(starts, last - window, side="right")
                ).astype(float).tolist()

    def write(self, topic: str, step: int, message: Any) -> None:
        if topic == topics.recorded(topics.CLOCK):
            if step % 100 == 0 and step >= self.min_iterations and self.delivered >= self.stop_at:
                self.metrics.iterations = step
                raise _Stop
        elif topic == topics.recorded(topics.EVENTS):
            self.metrics.world_event(message)
            if message.kind == DELIVERY:
                self.delivered += 1
        elif topic in (topics.recorded(topics.QUERY), topics.recorded(topics.RESPONSE)):
            self.metrics.knowledge_message(message)
            if topic == topics.recorded(topics.QUERY):
                self.asked.setdefault((message.asker, message.query_id), step)
        elif topic.endswith("/knowledge"):
            self.metrics.knowledge_state(message)


def run_one(job: tuple[str, str, int, int, int, float]) -> dict[str, list[float]]:
    """One trial: (experiment path, condition, trial, iterations, min iterations, stop fraction)."""
    path, condition, trial, iterations, min_iterations, stop_fraction = job
    spec = load_experiment(path).spec(condition, trial, iterations=iterations)
    n_targets = spec.world.n_targets
    metrics = MetricsAccumulator(list(spec.kinds), spec.iterations)
    sink = _StopSink(metrics, math.ceil(stop_fraction * n_targets - 1e-9), min_iterations)
    with contextlib.suppress(_Stop):
        run_trial(spec, sinks=[sink])
    rows = metrics.finish()
    out = {key: [row[key] for row in rows] for key in KEEP if key != "open_queries"}
    out["open_queries"] = sink.open_queries(out["iteration"], spec.brain.query_timeout)
    return out | {"n_targets": n_targets}


def experiment_file(base: Path, overrides: dict[str, Any], tmpdir: Path) -> Path:
    """``base`` itself, or a temporary copy whose defaults carry ``overrides`` ({"world.x": v})."""
    if not overrides:
        return base
    data = yaml.safe_load(base.read_text(encoding="utf-8"))
    if "extends" in data:
        data["extends"] = str((base.parent / data["extends"]).resolve())
    for dotted, value in overrides.items():
        section, key = dotted.split(".", 1)
        data.setdefault(section, {})[key] = value
    path = tmpdir / f"calibration_{len(list(tmpdir.glob('*.yaml')))}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


@dataclass
class Runs:
    """Our trials of one configuration, on a common iteration grid (NaN past an early stop)."""

    n_targets: int
    iteration: np.ndarray
    data: dict[str, np.ndarray] = field(default_factory=dict)  # key -> (trials, rows)


def collect(results: list[dict[str, list[float]]], pad: bool) -> Runs:
    length = max(len(r["iteration"]) for r in results)
    step = 100
    grid = np.arange(length) * step
    data = {}
    for key in KEEP[1:]:
        table = np.full((len(results), length), np.nan)
        for i, r in enumerate(results):
            values = np.asarray(r[key], dtype=float)
            table[i, : values.size] = values
            if pad and values.size < length:
                table[i, values.size:] = values[-1]
        data[key] = table
    return Runs(int(results[0]["n_targets"]), grid, data)


def run_configurations(path: Path, conditions: list[str], trials: range, jobs: int,
                       min_iterations: int, spec_iterations: dict[str, int],
                       saved: list[dict[str, Any]] | None = None) -> tuple[dict[str, Runs], list[dict[str, Any]]]:
    """Run every trial (``jobs`` worker processes), each to ``spec_iterations`` or until all is collected.

    ``saved`` are trials run before (``--save`` of an earlier chunk): they join the new ones.
    Returns the runs per condition and every trial's rows (what ``--save`` writes).
    """
    work = []
    for condition in conditions:
        for t in trials:
            # run to the report length, stopping early only once all is collected and the figures are in
            work.append((str(path), condition, t, spec_iterations[condition], min_iterations, 1.0))
    if jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            results = list(pool.map(run_one, work))
    else:
        results = [run_one(job) for job in work]
    done = list(saved or []) + [r | {"condition": job[1], "trial": job[2]} for job, r in zip(work, results, strict=True)]
    out = {}
    for condition in sorted({r["condition"] for r in done}, key=list(REFERENCE_TARGETS).index):
        out[condition] = collect([r for r in done if r["condition"] == condition], pad=True)
    return out, done


# ---------------------------------------------------------------------------
# figures


def crossing(iteration: np.ndarray, delivered: np.ndarray, count: float) -> float:
    """First logged iteration at which ``delivered >= count`` (NaN if never)."""
    hit = np.flatnonzero(np.asarray(delivered) >= count - 1e-9)
    return float(iteration[hit[0]]) if hit.size else math.nan


def value_at(iteration: np.ndarray, values: np.ndarray, at: float) -> float:
    """The value of the row at iteration ``at`` (the last row before it when not logged)."""
    idx = np.searchsorted(iteration, at, side="right") - 1
    return float(values[idx]) if idx >= 0 and not np.isnan(values[idx]) else math.nan


@dataclass
class Figure:
    name: str
    ours: list[float]
    ref: list[float]
    goal: bool = True

    @staticmethod
    def _mean(values: list[float]) -> float:
        v = [x for x in values if not math.isnan(x)]
        return float(np.mean(v)) if len(v) == len(values) and v else math.nan

    @staticmethod
    def _sd(values: list[float]) -> float:
        v = [x for x in values if not math.isnan(x)]
        return float(np.std(v, ddof=1)) if len(v) > 1 else math.nan

    @property
    def ours_mean(self) -> float:
        return self._mean(self.ours)

    @property
    def ref_mean(self) -> float:
        return self._mean(self.ref)

    @property
    def error(self) -> float:
        """Relative error of our mean, (ours - ref) / ref (NaN when a trial never got there)."""
        return (self.ours_mean - self.ref_mean) / self.ref_mean

    @property
    def ref_interval(self) -> tuple[float, float]:
        """The reference's trial-to-trial 95 % interval, mean +- t(0.975, n - 1) sd (NaN for < 2 trials)."""
        n = len(self.ref)
        if n < 2 or math.isnan(self.ref_mean):
            return (math.nan, math.nan)
        half = t975(n - 1) * self._sd(self.ref)
        return (self.ref_mean - half, self.ref_mean + half)

    @property
    def ok(self) -> bool:
        if math.isnan(self.error):
            return False
        low, high = self.ref_interval
        return abs(self.error) <= TOLERANCE or (low <= self.ours_mean <= high)


def figures(ours: dict[str, Runs], ref: dict[str, list[dict[str, np.ndarray]]]) -> list[Figure]:
    out = []
    for condition, runs in ours.items():
        trials = ref.get(condition, [])
        out += collection_figures(condition, runs, trials)
        for at in KNOWLEDGE_AT:
            o = [value_at(runs.iteration, k, at) for k in runs.data["knowledge_pct"]]
            r = [value_at(t["iteration"], t["knowledge_pct"], at) for t in trials]
            out.append(Figure(f"{condition} Knowledge% at {at // 1000}k", o, r))
        at = TRAFFIC_AT.get(condition)
        if at is not None:
            for key, label in (("queries_sent", "queries"), ("responses_sent", "responses")):
                o = [value_at(runs.iteration, v, at) for v in runs.data[key]]
                r = [value_at(t["iteration"], t[key], at) for t in trials]
                out.append(Figure(f"{condition} {label} by {at}", o, r))
            o = [value_at(runs.iteration, v, at) for v in runs.data["grafted"]]
            out.append(Figure(f"{condition} grafts by {at}", o, [value_at(t["iteration"], t["responses_sent"], at)
                                                                   for t in trials], goal=False))
            low, high = OPEN_QUERIES_OVER
            o = [mean_over(runs.iteration, v, low, high) for v in runs.data["open_queries"]]
            r = [mean_over(t["iteration"], t["open_queries"], low, high) for t in trials]
            out.append(Figure(f"{condition} open queries, mean {low}-{high // 1000}k", o, r))
    return out


def collection_figures(condition: str, runs: Runs, trials: list[dict[str, np.ndarray]]) -> list[Figure]:
    """Iterations to 50, 90 and 100 % collected; information only where a reference trial never got there."""
    out = []
    for frac in FRACTIONS:
        o = [crossing(runs.iteration, d, frac * runs.n_targets) for d in runs.data["delivered"]]
        r = [crossing(t["iteration"], t["delivered"], frac * REFERENCE_TARGETS[condition]) for t in trials]
        reached = all(not math.isnan(v) for v in r)
        out.append(Figure(f"{condition} {int(frac * 100)} % collected at", o, r, goal=reached))
    return out


def mean_over(iteration: np.ndarray, values: np.ndarray, low: float, high: float) -> float:
    """Mean of the rows logged at iterations ``low .. high``."""
    keep = (np.asarray(iteration) >= low) & (np.asarray(iteration) <= high)
    chosen = np.asarray(values, dtype=float)[keep]
    return float(chosen.mean()) if chosen.size and not np.isnan(chosen).any() else math.nan


def fmt(mean: float, values: list[float]) -> str:
    if math.isnan(mean):
        done = sum(not math.isnan(v) for v in values)
        return f"n/a ({done}/{len(values)} reached)"
    sd = Figure._sd(values)
    if mean >= 100:
        return f"{mean:7.0f} ± {sd:5.0f}"
    return f"{mean:7.1f} ± {sd:5.1f}"


def print_table(figs: list[Figure], trials: dict[str, int], ref_trials: dict[str, int]) -> None:
    head = f"{'figure':40s} {'ours (mean ± sd)':>20s} {'reference':>20s} {'error':>8s}  verdict"
    print(head)
    print("-" * len(head))
    for f in figs:
        err = f.error
        e = "   n/a" if math.isnan(err) else f"{100 * err:+6.1f} %"
        verdict = ("PASS" if f.ok else "FAIL") if f.goal else "(info)"
        print(f"{f.name:40s} {fmt(f.ours_mean, f.ours):>20s} {fmt(f.ref_mean, f.ref):>20s} {e:>8s}  {verdict}")
    print("trials: " + ", ".join(f"{c}: ours {trials[c]}, reference {ref_trials.get(c, 0)}" for c in trials))


def markdown_table(figs: list[Figure]) -> str:
    lines = ["| figure | ours (mean ± sd) | reference (mean ± sd) | error | verdict |",
             "|---|---|---|---|---|"]
    for f in figs:
        err = f.error
        e = "n/a" if math.isnan(err) else f"{100 * err:+.1f} %"
        verdict = ("**pass**" if f.ok else "**FAIL**") if f.goal else "info"
        lines.append(f"| {f.name} | {fmt(f.ours_mean, f.ours).strip()} | {fmt(f.ref_mean, f.ref).strip()} "
                     f"| {e} | {verdict} |")
    return "\n".join(lines)


# ---------------------------------------------------------------------------
# the plot


# Student t quantiles t(0.975, df) for the 95 % band (no scipy needed).
_T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262,
         10: 2.228, 11: 2.201, 12: 2.179, 13: 2.160, 14: 2.145, 15: 2.131, 16: 2.120, 17: 2.110,
         18: 2.101, 19: 2.093, 20: 2.086, 25: 2.060, 30: 2.042, 40: 2.021, 60: 2.000, 120: 1.980}


def t975(df: int) -> float:
    keys = sorted(_T975)
    return _T975[max(k for k in keys if k <= df)] if df < keys[-1] else 1.96


def band(table: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and 95 % confidence band of the mean (Student t) over the rows of ``table``."""
    n = table.shape[0]
    mean = np.nanmean(table, axis=0)
    if n < 2:
        return mean, mean, mean
    half = t975(n - 1) * np.nanstd(table, axis=0, ddof=1) / math.sqrt(n)
    return mean, mean - half, mean + half


def reference_grid(trials: list[dict[str, np.ndarray]], key: str, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Reference trials on the iterations every trial logged (100-iteration grid)."""
    end = min(t["iteration"][-1] for t in trials)
    grid = np.arange(100, end + 1, 100, dtype=float)
    table = np.array([np.interp(grid, t["iteration"], t[key]) * scale for t in trials])
    return grid, table


PANELS = (("delivered", "targets collected (%)"), ("knowledge_pct", "Knowledge%"),
          ("open_queries", "open queries (Cur. Lrn Req.)"))


def plot(ours: dict[str, Runs], ref: dict[str, list[dict[str, np.ndarray]]], out: Path) -> None:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    rows = list(ours)
    fig, axes = plt.subplots(len(rows), len(PANELS), figsize=(5.0 * len(PANELS), 3.8 * len(rows)), squeeze=False)
    for row, condition in zip(axes, rows, strict=True):
        for ax, (key, label) in zip(row, PANELS, strict=True):
            draw_panel(ax, condition, key, label, ours[condition], ref.get(condition, []))
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def draw_panel(ax: Any, condition: str, key: str, label: str, runs: Runs, trials: list[dict[str, np.ndarray]]) -> None:
    """One curve of ours (mean, 95 % band) beside the reference's."""
    scale_ours = 100.0 / runs.n_targets if key == "delivered" else 1.0
    scale_ref = 100.0 / REFERENCE_TARGETS[condition] if key == "delivered" else 1.0
    m, lo, hi = band(runs.data[key] * scale_ours)
    ax.plot(runs.iteration, m, color="tab:blue", label=f"ephem ({runs.data[key].shape[0]} trials)")
    ax.fill_between(runs.iteration, lo, hi, color="tab:blue", alpha=0.25, linewidth=0)
    if trials:
        grid, table = reference_grid(trials, key, scale_ref)
        m, lo, hi = band(table)
        ax.plot(grid, m, color="tab:red", label=f"KT-BT reference ({len(trials)} trials)")
        ax.fill_between(grid, lo, hi, color="tab:red", alpha=0.2, linewidth=0)
    ax.set_title(f"{condition}: {label}")
    ax.set_xlabel("iterations (0.02 s each)")
    ax.set_xlim(0, REPORT_ITERATIONS.get(condition, runs.iteration[-1]))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")


# ---------------------------------------------------------------------------
# main


def parse_value(text: str) -> Any:
    return yaml.safe_load(text)


def parse_sets(items: list[str]) -> dict[str, Any]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or "." not in key or key.split(".", 1)[0] not in ("world", "brain"):
            raise SystemExit(f"--set {item!r}: expected world.KEY=VALUE or brain.KEY=VALUE")
        out[key] = parse_value(value)
    return out


def load_references(conditions: list[str]) -> dict[str, list[dict[str, np.ndarray]]]:
    grid = load_grid(GRID)
    return {c: parse_reference(grid[c]) for c in conditions}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=10, help="trials per configuration (default 10)")
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                        help="worker processes (default 2)")
    parser.add_argument("--conditions", default="EL_25_25,NL", help="comma-separated (default EL_25_25,NL)")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="override a default (world.* or brain.*), repeatable")
    parser.add_argument("--first-trial", type=int, default=0, help="index of the first trial to run (chunks)")
    parser.add_argument("--save", type=Path, help="write every trial's rows here (JSON), to join a later chunk")
    parser.add_argument("--load", type=Path, action="append", default=[],
                        help="trials saved by an earlier chunk (--save), joined to this run's; repeatable")
    parser.add_argument("--iterations", type=int, help="run this long instead (a smoke test: figures past it are n/a)")
    parser.add_argument("--out", type=Path, default=PLOT, help=f"plot path (default {PLOT.relative_to(ROOT)})")
    parser.add_argument("--no-plot", action="store_true")
    parser.add_argument("--markdown", action="store_true", help="also print the table as markdown")
    args = parser.parse_args(argv)
    args.conditions = [c for c in args.conditions.split(",") if c]
    if args.load:  # the saved chunks' conditions are compared too
        args.conditions = list(dict.fromkeys(args.conditions + [
            t["condition"] for file in args.load for t in json.loads(file.read_text(encoding="utf-8"))]))
    for c in args.conditions:
        if c not in REFERENCE_TARGETS:
            raise SystemExit(f"--conditions: {c!r} has no reference data (known: {', '.join(REFERENCE_TARGETS)})")
    base = parse_sets(args.set)
    refs = load_references(args.conditions)
    with tempfile.TemporaryDirectory(prefix="ephem_calibrate_") as tmp:
        tmpdir = Path(tmp)
        path = experiment_file(CONFIG, base, tmpdir)
        start = time.perf_counter()
        length = {c: args.iterations or REPORT_ITERATIONS[c] for c in args.conditions}
        saved = [trial for file in args.load for trial in json.loads(file.read_text(encoding="utf-8"))]
        trials = range(args.first_trial, args.first_trial + args.trials)
        ours, done = run_configurations(path, args.conditions, trials, args.jobs,
                                        min(MIN_ITERATIONS, *length.values()), length, saved)
        elapsed = time.perf_counter() - start
    if args.save:
        args.save.write_text(json.dumps(done), encoding="utf-8")
    figs = figures(ours, refs)
    print(f"ephem vs KT-BT reference ({elapsed:.0f} s; overrides: {base or 'none, config/defaults.yaml'})")
    print_table(figs, {c: ours[c].data["delivered"].shape[0] for c in ours}, {c: len(refs[c]) for c in refs})
    if args.markdown:
        print()
        print(markdown_table(figs))
    if not args.no_plot:
        plot(ours, refs, args.out)
        print(f"plot: {args.out}")
    return 0 if all(f.ok for f in figs if f.goal) else 1


if __name__ == "__main__":
    sys.exit(main())
