"""Per-trial figures and per-condition aggregation of the trials read from a run's bags."""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ephem_analysis.bags import TrialResult
from ephem_analysis.discover import Failure
from ephem_analysis.metrics import COLUMNS
from ephem_analysis.runs import fingerprint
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
    source: str = ""  # the trials' condition in their experiment file (default: ``name``)
    label: str = ""  # the run's label in a multi-run analysis

    def __post_init__(self) -> None:
        self.source = self.source or self.name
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
                     labels: Mapping[Path, str] | None = None, order: Sequence[str] = (),
                     ) -> tuple[dict[str, Condition], list[Failure], list[str]]:
    """Conditions of the clean, distinct trials; duplicates fail, incomplete and perturbed trials are noted.

    Bags are told apart by their run's label, condition and configuration
    fingerprint (:func:`~ephem_analysis.runs.fingerprint`, seed included): the
    same three twice is the same trial, kept once. The trials of one condition
    and label that share a configuration but their seed form one group; a
    condition holding several such groups (other ``--set`` values, another
    run) names each ``<condition>@<label>`` (``#k`` if a label has several).
    ``order`` lists conditions first (the experiment files' order).

    A perturbed trial (complete, but robots missing, barrier timeouts, foreign
    messages, ...: :class:`~ephem_core.integrity.Verdict`) is left out of the
    statistics too, unless ``include_perturbed``; incomplete ones always are.
    """
    labels = labels or {}
    seen: dict[tuple[str, str, str], TrialResult] = {}
    failures: list[Failure] = []
    notes: list[str] = []
    grouped: dict[tuple[str, str, str], list[TrialResult]] = defaultdict(list)
    for result in results:
        label = labels.get(result.path, "")
        key = (label, result.condition, fingerprint(result.spec))
        if key in seen:
            failures.append(Failure(result.path, f"{result.path}: duplicate of {seen[key].path} (condition "
                                                 f"{result.condition}, the same configuration {key[2]}): skipped"))
            continue
        seen[key] = result
        if _statistics_note(result, include_perturbed, notes):
            grouped[(label, result.condition, fingerprint(result.spec, without=("seed", "iterations")))].append(result)
    names = _group_names(list(grouped), notes)
    position = {c: i for i, c in enumerate(condition_order_of(order, {k[1] for k in grouped}))}
    label_rank = {label: i for i, label in enumerate(dict.fromkeys(labels.values()))}
    ordered = sorted(grouped, key=lambda k: (position[k[1]], label_rank.get(k[0], 0), names[k]))
    conditions = {names[k]: Condition(names[k], grouped[k], source=k[1], label=k[0]) for k in ordered}
    for name, condition in conditions.items():
        _length_notes(name, condition, notes)
    return conditions, failures, notes


def condition_order_of(order: Sequence[str], names: set[str]) -> list[str]:
    """``names`` in ``order`` first, then in the study's order and by name (numbers as numbers)."""
    first = [c for c in dict.fromkeys(order) if c in names]
    return first + sorted(names - set(first), key=condition_sort_key)


def _statistics_note(result: TrialResult, include_perturbed: bool, notes: list[str]) -> bool:
    """True if the trial enters the statistics; else (and for an included perturbed one) a note says why."""
    why = "; ".join(result.verdict.reasons)
    if result.verdict.authentication == "unauthenticated":
        why += "; unauthenticated (recorded without a trial key: docs/robustness.md)"
    if not result.complete:
        notes.append(f"{result.path}: incomplete ({result.steps} of {result.spec.get('iterations')} steps held "
                     f"from step 0; {why}): its per-trial CSV is written, it is left out of the condition "
                     "statistics")
        return False
    if not result.clean:
        if not include_perturbed:
            notes.append(f"{result.path}: perturbed ({why}): its per-trial CSV is written, it is left out of "
                         "the condition statistics (--include-perturbed keeps it)")
            return False
        notes.append(f"{result.path}: perturbed ({why}): INCLUDED in the statistics (--include-perturbed)")
    return True


def _group_names(keys: Sequence[tuple[str, str, str]], notes: list[str]) -> dict[tuple[str, str, str], str]:
    """Each (label, condition, configuration) group's name: the condition's, unless it has several groups."""
    names: dict[tuple[str, str, str], str] = {}
    by_condition: dict[str, list[tuple[str, str, str]]] = defaultdict(list)
    for key in keys:
        by_condition[key[1]].append(key)
    for condition, group in by_condition.items():
        if len(group) == 1:
            names[group[0]] = condition
            continue
        per_label: dict[str, int] = defaultdict(int)
        for label, _, _ in group:
            per_label[label] += 1
        counters: dict[str, int] = defaultdict(int)
        for key in group:
            label = key[0]
            counters[label] += 1
            name = f"{condition}@{label}" if label else condition
            names[key] = name if per_label[label] == 1 else f"{name}#{counters[label]}"
        notes.append(f"condition {condition} holds trials of {len(group)} configurations (other settings or "
                     f"runs): analysed apart as {', '.join(names[k] for k in group)}")
    return names


def _length_notes(name: str, condition: Condition, notes: list[str]) -> None:
    lengths = {int(t.spec.get("iterations", 0)) for t in condition.trials}
    if len(lengths) > 1:
        notes.append(f"condition {name} mixes trials of different lengths ({sorted(lengths)} iterations)")
    stopped = [t for t in condition.trials if t.stopped_early]
    if stopped:
        percent = stopped[0].spec.get("stop_at_delivered")
        notes.append(f"condition {name}: {len(stopped)} of {len(condition.trials)} trials stopped early "
                     f"({percent:g} % of the targets delivered, after "
                     f"{', '.join(str(t.steps) for t in stopped)} iterations); their curves hold their last value")
