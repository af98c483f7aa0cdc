"""The runs of an analysis: each run folder's label and how it was made, the condition order, bag fingerprints.

``analyze RUN1 RUN2 ...`` puts several runs into one set of tables. A run's
``label`` is the ``sweep --label`` kept in its ``sweep.yaml``, else the
folder's name; its ``--set`` overrides, grid and command come from the same
file and are listed in report.md. Conditions are ordered as the experiment
files list them (the order ``sweep.yaml`` keeps), then, for bags no sweep
wrote, in the study's order and by name with numbers read as numbers (T1K
before T10K).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ephem_analysis.study import condition_sort_key

__all__ = ["MANIFEST_FILE", "Run", "condition_order", "fingerprint", "read_run", "unique_labels"]

MANIFEST_FILE = "sweep.yaml"  # written by sweep (ephem_bringup.sweep.layout)
# Not part of a trial's configuration: its place in a run, and the run's name.
_PLACE_KEYS = ("experiment", "condition", "trial")


@dataclass(frozen=True)
class Run:
    """One run folder of an analysis."""

    path: Path
    label: str
    manifest: Mapping[str, Any] = field(default_factory=dict)

    @property
    def overrides(self) -> list[str]:
        return [str(o) for o in self.manifest.get("overrides") or []]

    @property
    def grid(self) -> list[str]:
        return [str(g) for g in self.manifest.get("grid") or []]

    @property
    def conditions(self) -> list[str]:
        """The run's conditions in its experiment file's order (empty: no sweep.yaml)."""
        listed = self.manifest.get("conditions")
        return [str(c) for c in listed] if isinstance(listed, Mapping) else []


def read_run(path: Path) -> Run:
    """A run folder with its ``sweep.yaml`` if it has one (an unreadable one is treated as absent)."""
    manifest: Any = {}
    try:
        manifest = yaml.safe_load((path / MANIFEST_FILE).read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError):
        manifest = {}
    if not isinstance(manifest, Mapping):
        manifest = {}
    label = manifest.get("label") or path.resolve().name
    return Run(path, str(label), manifest)


def unique_labels(runs: Sequence[Run]) -> list[Run]:
    """The runs with distinct labels: a label given twice gets ``-2``, ``-3``, ... on the later runs."""
    seen: dict[str, int] = {}
    out = []
    for run in runs:
        count = seen.get(run.label, 0) + 1
        seen[run.label] = count
        out.append(run if count == 1 else Run(run.path, f"{run.label}-{count}", run.manifest))
    return out


def condition_order(runs: Sequence[Run], names: Iterable[str]) -> list[str]:
    """Every condition in ``names``: the experiment files' order first, the rest in study then natural order."""
    names = set(names)
    ordered: list[str] = []
    for run in runs:
        ordered += [c for c in run.conditions if c in names and c not in ordered]
    rest = sorted(names - set(ordered), key=condition_sort_key)
    return ordered + rest


def fingerprint(spec: Mapping[str, Any], without: Sequence[str] = ()) -> str:
    """A short digest of a trial's configuration (seed and iterations included), ``without`` some keys.

    Two bags with the same condition and fingerprint are the same trial; the
    condition's name and the trial's index are left out (they place the trial,
    they do not configure it).
    """
    kept = {k: v for k, v in spec.items() if k not in _PLACE_KEYS and k not in without}
    return hashlib.sha256(json.dumps(kept, sort_keys=True, default=str).encode()).hexdigest()[:12]
