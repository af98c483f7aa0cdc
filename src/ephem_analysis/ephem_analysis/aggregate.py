"""Per-trial figures and per-condition aggregation of the trials read from a run's bags."""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ephem_analysis.bags import TrialResult
from ephem_analysis.discover import Failure
from ephem_analysis.metrics import COLUMNS
from ephem_analysis.stats import mean_ci
from ephem_analysis.study import condition_sort_key

__all__ = ["FIGURES", "IDENTITY_KEYS", "METRIC_COLUMNS", "Condition", "TrialFigures", "group_conditions",
           "identical_settings", "settings_of", "total_targets", "trial_figures"]

METRIC_COLUMNS = [c for c in COLUMNS if c != "iteration"]
# A trial's identity, not a setting: left out when settings are compared.
IDENTITY_KEYS = ("condition", "trial", "seed", "experiment")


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
        end = max((int(t.rows[-1]["iteration"]) for t in self.trials if t.rows), default=0)
        for trial in self.trials:
            for row in held_to(trial.rows, end):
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


def held_to(rows: list[dict[str, float]], end: int) -> list[dict[str, float]]:
    """A trial's rows through iteration ``end``: one stopped early holds its last row's values."""
    if not rows or int(rows[-1]["iteration"]) >= end:
        return rows
    last = rows[-1]
    period = int(rows[1]["iteration"] - rows[0]["iteration"]) if len(rows) > 1 else 100
    held = [dict(last, iteration=float(i)) for i in range(int(last["iteration"]) + period, end + 1, period)]
    return rows + held


def settings_of(spec: Mapping[str, Any]) -> dict[str, Any]:
    """A trial's settings as flat ``{dotted key: scalar}`` (lists as JSON, kinds as ``robots_<kind>`` counts)."""
    flat: dict[str, Any] = {}

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, Mapping):
            for key in sorted(value):
                walk(f"{prefix}.{key}" if prefix else str(key), value[key])
        elif isinstance(value, (list, tuple)):
            flat[prefix] = json.dumps(list(value))
        else:
            flat[prefix] = value

    for key, value in spec.items():
        if key in IDENTITY_KEYS:
            continue
        if key == "kinds" and isinstance(value, str):
            for kind in sorted(set(value)):
                flat[f"robots_{kind}"] = value.count(kind)
            continue
        walk(str(key), value)
    return flat


def identical_settings(conditions: Sequence[Condition]) -> dict[str, str]:
    """Condition name -> the first earlier condition with the very same settings (e.g. M4 -> T20K)."""
    first: dict[str, str] = {}
    twins: dict[str, str] = {}
    for condition in conditions:
        key = json.dumps(settings_of(condition.spec), sort_keys=True, default=str)
        if key in first:
            twins[condition.name] = first[key]
        else:
            first[key] = condition.name
    return twins


def group_conditions(results: Sequence[TrialResult], include_perturbed: bool = False,
                     ) -> tuple[dict[str, Condition], list[Failure], list[str]]:
    """Conditions of the clean, distinct trials; duplicates fail, incomplete and perturbed trials are noted.

    A perturbed trial (complete, but robots missing, barrier timeouts, foreign
    messages, ...: :class:`~ephem_core.integrity.Verdict`) is left out of the
    statistics too, unless ``include_perturbed``; incomplete ones always are.
    """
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
        why = "; ".join(result.verdict.reasons)
        if result.verdict.authentication == "unauthenticated":
            why += "; unauthenticated (recorded without a trial key: docs/robustness.md)"
        if not result.complete:
            notes.append(f"{result.path}: incomplete ({result.steps} of {result.spec.get('iterations')} steps held "
                         f"from step 0; {why}): its per-trial CSV is written, it is left out of the condition "
                         "statistics")
            continue
        if not result.clean:
            if not include_perturbed:
                notes.append(f"{result.path}: perturbed ({why}): its per-trial CSV is written, it is left out of "
                             "the condition statistics (--include-perturbed keeps it)")
                continue
            notes.append(f"{result.path}: perturbed ({why}): INCLUDED in the statistics (--include-perturbed)")
        grouped[result.condition].append(result)
    ordered = sorted(grouped.items(), key=lambda kv: condition_sort_key(kv[0]))
    conditions = {name: Condition(name, trials) for name, trials in ordered}
    for name, condition in conditions.items():
        lengths = {int(t.spec.get("iterations", 0)) for t in condition.trials}
        if len(lengths) > 1:
            notes.append(f"condition {name} mixes trials of different lengths ({sorted(lengths)} iterations)")
        stopped = [t for t in condition.trials if t.stopped_early]
        if stopped:
            percent = stopped[0].spec.get("stop_at_delivered")
            notes.append(f"condition {name}: {len(stopped)} of {len(condition.trials)} trials stopped early "
                         f"({percent:g} % of the targets delivered, after "
                         f"{', '.join(str(t.steps) for t in stopped)} iterations); their curves hold their last value")
    return conditions, failures, notes
