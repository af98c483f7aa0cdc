"""Tidy tables of a run: one row per trial and sampled iteration (``steps``), one row per trial (``trials``).

Both carry the same keys: ``condition``, ``trial``, ``seed``, ``label`` (the
run's: ``sweep --label``, else its folder's name) and every parameter that
differs anywhere in the set of runs analysed together (dotted keys of the
trial's settings, e.g. ``brain.memory_duration``; the robot kinds as
``robots_<kind>`` counts), so every trial of one or several runs loads into
pandas at once::

    import pandas as pd
    steps = pd.read_parquet("runs/x/analysis/steps.parquet")

``condition`` and ``label`` are ordered categoricals: conditions in their
experiment file's order (T1K before T10K), labels in the order the runs were
given, so ``groupby`` and plots keep that order.

``steps`` columns after the keys: ``iteration``, ``time_s`` (iteration x the
trial's ``world.dt``), ``targets`` and ``targets_<colour>`` (delivered),
``knowledge_pct``, ``knowing_<colour>`` (robots holding that colour),
``robots_knowing_<k>`` (robots knowing k colours), ``queries``,
``responses``, ``grafts``, ``evictions``, ``forgets``, ``rejected``,
``duplicates`` (cumulative, swarm totals), then every other metrics column
under its own name (:data:`ephem_analysis.metrics.COLUMNS`). ``trials`` columns after the keys:
``bag``, ``complete``, ``steps``, the per-trial figures of the report, and the learning
modes' ``learned_direct``, ``learned_passive``, ``learned_buffered``, ``borrowed``,
``messages_per_subtree`` and ``messages_per_target`` (:mod:`ephem_analysis.modes_report`).
Each table is written as Parquet (pyarrow) and as CSV.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ephem_core.messages import COLOUR_LETTERS

from ephem_analysis.aggregate import condition_order_of, settings_of, trial_figures
from ephem_analysis.bags import TrialResult, dt_ns_of
from ephem_analysis.metrics import COLUMNS
from ephem_analysis.modes_report import EFFICIENCY

__all__ = ["KEY_COLUMNS", "STEP_COLUMNS", "TRIAL_FIGURES", "differing_parameters", "steps_frame", "trials_frame",
           "write_tidy"]

KEY_COLUMNS = ["condition", "trial", "seed", "label"]

# steps column <- metrics column
_NAMED = {
    "delivered": "targets",
    **{f"delivered_{c}": f"targets_{c}" for c in COLOUR_LETTERS},
    "knowledge_pct": "knowledge_pct",
    **{f"know_{c}": f"knowing_{c}" for c in COLOUR_LETTERS},
    **{f"robots_knowing_{k}": f"robots_knowing_{k}" for k in range(5)},
    "queries_sent": "queries",
    "responses_sent": "responses",
    "grafted": "grafts",
    "evicted": "evictions",
    "forgotten": "forgets",
    "rejected": "rejected",
    "duplicates": "duplicates",
}
# Every other metrics column (e.g. the learning modes' counters) keeps its own name.
_RENAMED = {**_NAMED, **{c: c for c in COLUMNS if c != "iteration" and c not in _NAMED}}
STEP_COLUMNS = ["iteration", "time_s", *_RENAMED.values()]
TRIAL_FIGURES = ["initial_knowledge_pct", "final_knowledge_pct", "final_targets", "mean_targets", "t50_iteration",
                 "t90_iteration", "t50_s", "t90_s", "queries", "responses", "grafts", "forgets", "evictions",
                 # the learning modes (ephem_analysis.modes_report): how subtrees were learned, and what they cost
                 "learned_direct", "learned_passive", "learned_buffered", "borrowed", "messages_per_subtree",
                 "messages_per_target"]


def differing_parameters(results: Sequence[TrialResult]) -> list[str]:
    """The setting keys whose value is not the same for every trial (absent counts as a value)."""
    settings = [settings_of(r.spec) for r in results]
    keys = sorted({k for s in settings for k in s})
    missing = object()
    return [k for k in keys if len({json.dumps(s.get(k, missing), default=str) for s in settings}) > 1]


def _uniform(frame: Any, parameters: Sequence[str]) -> Any:
    """Parameter columns whose values are of mixed kinds (e.g. a number and a string) become strings."""
    for key in parameters:
        kinds = {"number" if isinstance(v, (int, float)) and not isinstance(v, bool) else type(v).__name__
                 for v in frame[key] if v is not None}
        if len(kinds) > 1:
            frame[key] = [None if v is None else str(v) for v in frame[key]]
    return frame


def _ordered(frame: Any, labels: Mapping[Path, str] | None, order: Sequence[str] | None) -> Any:
    """``condition`` and ``label`` as ordered categoricals (experiment order; the runs' order)."""
    import pandas as pd  # type: ignore[import-untyped]  # untyped; pandas-stubs not pinned

    conditions = condition_order_of(order or (), set(frame["condition"]))
    frame["condition"] = pd.Categorical(frame["condition"], categories=conditions, ordered=True)
    runs = list(dict.fromkeys((labels or {}).values())) or sorted(set(frame["label"]))
    runs += sorted(set(frame["label"]) - set(runs))
    frame["label"] = pd.Categorical(frame["label"], categories=runs, ordered=True)
    return frame


def _keys(result: TrialResult, parameters: Sequence[str], settings: Mapping[str, Any],
          labels: Mapping[Path, str] | None = None) -> dict[str, Any]:
    row: dict[str, Any] = {"condition": result.condition, "trial": result.trial, "seed": result.spec.get("seed"),
                           "label": (labels or {}).get(result.path, "")}
    for key in parameters:
        value = settings.get(key)
        if key.startswith("robots_") and value is None:
            value = 0  # a kind this trial has none of
        row[key] = value
    return row


def steps_frame(results: Sequence[TrialResult], parameters: Sequence[str] | None = None,
                labels: Mapping[Path, str] | None = None, order: Sequence[str] | None = None) -> Any:
    """The ``steps`` table (a pandas DataFrame) of the trials; ``labels``: bag path -> its run's label."""
    import pandas as pd

    parameters = differing_parameters(results) if parameters is None else list(parameters)
    records = []
    for result in results:
        keys = _keys(result, parameters, settings_of(result.spec), labels)
        dt = dt_ns_of(result.spec) / 1e9
        for row in result.rows:
            record = dict(keys)
            record["iteration"] = int(row["iteration"])
            record["time_s"] = round(int(row["iteration"]) * dt, 9)
            for source, column in _RENAMED.items():
                record[column] = row[source]
            records.append(record)
    frame = pd.DataFrame.from_records(records, columns=[*KEY_COLUMNS, *parameters, *STEP_COLUMNS])
    return _ordered(_uniform(frame, parameters), labels, order)


def _relative(path: Path, run_dir: Path | None) -> str:
    if run_dir is not None:
        try:
            return str(path.relative_to(run_dir))
        except ValueError:
            pass
    return str(path)


def trials_frame(results: Sequence[TrialResult], parameters: Sequence[str] | None = None,
                 run_dir: Path | None = None, labels: Mapping[Path, str] | None = None,
                 order: Sequence[str] | None = None) -> Any:
    """The ``trials`` table (a pandas DataFrame): one row per trial, the report's per-trial figures.

    ``bag`` is the bag's folder relative to ``run_dir`` when below it (so two
    runs of the same trials give the same table wherever they are).
    """
    import pandas as pd

    parameters = differing_parameters(results) if parameters is None else list(parameters)
    records = []
    for result in results:
        figures = trial_figures(result)
        dt = dt_ns_of(result.spec) / 1e9
        record = _keys(result, parameters, settings_of(result.spec), labels)
        record.update({
            "bag": _relative(result.path, run_dir),
            "complete": bool(result.complete),
            "steps": int(result.steps),
            "initial_knowledge_pct": figures.initial_knowledge,
            "final_knowledge_pct": figures.final_knowledge,
            "final_targets": int(figures.final_targets),
            "mean_targets": figures.mean_targets,
            "t50_iteration": figures.t50,
            "t90_iteration": figures.t90,
            "t50_s": figures.t50 * dt if math.isfinite(figures.t50) else math.nan,
            "t90_s": figures.t90 * dt if math.isfinite(figures.t90) else math.nan,
            "queries": int(figures.queries),
            "responses": int(figures.responses),
            "grafts": int(figures.grafted),
            "forgets": int(figures.forgotten),
            "evictions": int(figures.evicted),
            "learned_direct": int(EFFICIENCY["direct"](result)),
            "learned_passive": int(EFFICIENCY["passive"](result)),
            "learned_buffered": int(EFFICIENCY["buffered"](result)),
            "borrowed": int(EFFICIENCY["borrowed"](result)),
            "messages_per_subtree": EFFICIENCY["per_subtree"](result),
            "messages_per_target": EFFICIENCY["per_target"](result),
        })
        records.append(record)
    columns = [*KEY_COLUMNS, *parameters, "bag", "complete", "steps", *TRIAL_FIGURES]
    return _ordered(_uniform(pd.DataFrame.from_records(records, columns=columns), parameters), labels, order)


def write_tidy(out: Path, results: Sequence[TrialResult], run_dir: Path | None = None,
               labels: Mapping[Path, str] | None = None, order: Sequence[str] | None = None) -> list[Path]:
    """Write ``steps`` and ``trials`` as ``.parquet`` and ``.csv`` into ``out``; the paths written.

    ``labels`` maps each bag's path to its run's label; ``order`` lists the
    conditions in their experiment files' order.
    """
    parameters = differing_parameters(results)
    written = []
    for name, frame in (("steps", steps_frame(results, parameters, labels, order)),
                        ("trials", trials_frame(results, parameters, run_dir, labels, order))):
        frame.to_parquet(out / f"{name}.parquet", index=False)
        frame.to_csv(out / f"{name}.csv", index=False)
        written += [out / f"{name}.parquet", out / f"{name}.csv"]
    return written
