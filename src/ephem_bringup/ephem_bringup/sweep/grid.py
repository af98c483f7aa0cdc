"""``sweep --grid KEY=V1,V2,...``: an experiment's conditions crossed with parameter values, and ``--seeds``.

Each ``--grid`` gives one parameter (a ``--set`` key) and its values; the
sweep runs every condition of the file with every combination of the grid's
values. A combination's condition is named from its values: ``T1K`` with
``brain.comm_range=1.5`` is ``T1K_comm_range-1p5`` (``.`` reads ``p``, a
leading ``-`` reads ``m``); a file without ``conditions:`` gives just
``comm_range-1p5``. The crossed conditions are written as an experiment file
of their own, ``RUN_DIR/grid/<experiment>.yaml``, which extends the original:
every process of a trial (the ros backend's too) reads its condition there,
and a user can read what ran.
"""

from __future__ import annotations

import itertools
import os
import re
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ephem_core.config import load_experiment
from ephem_core.config.experiment import CONDITION_NAME, DEFAULT_CONDITION, Experiment, merge, read_file
from ephem_core.config.overrides import Override, parse_override
from ephem_core.errors import ConfigError

__all__ = ["GRID_DIR", "Grid", "GridAxis", "parse_grid", "parse_seeds"]

GRID_DIR = "grid"
MAX_SEEDS = 100_000


@dataclass(frozen=True)
class GridAxis:
    """One ``--grid KEY=V1,V2``: the key and one parsed override per value."""

    key: str
    values: tuple[Override, ...]

    @property
    def short(self) -> str:
        """The key's last part, which names conditions: ``comm_range``, ``I`` for ``trial.robots.I``."""
        return self.key.rsplit(".", 1)[-1]


def _split_values(text: str) -> list[str]:
    """``1,2`` -> ['1', '2']; commas inside brackets stay: ``[8,8],[4,4]`` -> ['[8,8]', '[4,4]']."""
    values, depth, current = [], 0, ""
    for char in text:
        depth += (char in "[{") - (char in "]}")
        if char == "," and depth == 0:
            values.append(current.strip())
            current = ""
        else:
            current += char
    values.append(current.strip())
    return values


def parse_grid(texts: Sequence[str]) -> list[GridAxis]:
    """The ``--grid`` options as axes, each value checked like a ``--set`` (ConfigError naming the option)."""
    axes: list[GridAxis] = []
    for text in texts:
        key, sep, raw = text.partition("=")
        key = key.strip()
        if not sep or not key or not raw.strip():
            raise ConfigError(f"--grid {text}: expected KEY=V1,V2,..., e.g. --grid brain.comm_range=1.0,2.0")
        if key.startswith("conditions."):
            raise ConfigError(f"--grid {text}: a grid crosses every condition; give the key without conditions.NAME")
        values = _split_values(raw)
        if "" in values:
            raise ConfigError(f"--grid {text}: an empty value (two commas, or a comma at the end)")
        if len(set(values)) < len(values):
            raise ConfigError(f"--grid {text}: a value is given twice")
        if any(a.key == key for a in axes):
            raise ConfigError(f"--grid {key}: given twice; put every value in one --grid {key}=V1,V2")
        try:
            overrides = tuple(parse_override(f"{key}={v}") for v in values)
        except ConfigError as error:
            raise ConfigError(f"--grid {text}: {str(error).removeprefix('--set ')}") from None
        axes.append(GridAxis(key, overrides))
    return axes


def value_name(override: Override) -> str:
    """A value as it reads in a condition name: ``1.5`` -> ``1p5``, ``-2`` -> ``m2``, ``[8, 8]`` -> ``8_8``."""
    text = override.text.partition("=")[2].strip()
    text = re.sub(r"^-", "m", text).replace(".", "p")
    text = re.sub(r"[^A-Za-z0-9_-]+", "_", text).strip("_")
    return text or "empty"


def _nested(override: Override) -> dict[str, Any]:
    """An override as the settings mapping a condition would hold: {section: {key: ... value}}."""
    value: Any = override.value
    for key in reversed(override.keys):
        value = {key: value}
    return {override.section: value}


@dataclass(frozen=True)
class Grid:
    """The crossed experiment: its file's content, and which crossed condition comes from which of the file's."""

    document: dict[str, Any]
    origin: dict[str, str]  # crossed condition -> the file's condition

    def select(self, names: Sequence[str]) -> list[str]:
        """``--conditions`` names: a crossed condition, or one of the file's (all its crossings)."""
        chosen: list[str] = []
        for name in names:
            matches = [name] if name in self.origin else [c for c, o in self.origin.items() if o == name]
            chosen += [c for c in matches if c not in chosen] or [name]  # an unknown name: the experiment says so
        return chosen

    @classmethod
    def build(cls, experiment_path: Path, axes: Sequence[GridAxis], overrides: Sequence[str]) -> Grid:
        path = Path(os.path.abspath(experiment_path))
        for text in overrides:
            key = text.partition("=")[0].strip()
            if any(key == a.key or key.endswith("." + a.key) for a in axes):
                raise ConfigError(f"--set {text}: the same key is in --grid; give its values in one of them")
        data = read_file(path)
        named = bool(data.get("conditions"))
        raw: Mapping[str, Any] = data.get("conditions") or {DEFAULT_CONDITION: {}}
        conditions: dict[str, Any] = {}
        origin: dict[str, str] = {}
        for base, settings in raw.items():
            for combination in itertools.product(*(a.values for a in axes)):
                suffix = "_".join(f"{a.short}-{value_name(v)}" for a, v in zip(axes, combination, strict=True))
                name = f"{base}_{suffix}" if named else suffix
                if not CONDITION_NAME.fullmatch(name):
                    raise ConfigError(f"--grid: the condition name {name!r} is too long or not a valid name "
                                      "(letters, digits, _ and -, at most 64); use fewer or shorter values")
                if name in conditions:
                    raise ConfigError(f"--grid: two combinations are both named {name!r}; use distinct values")
                own: dict[str, Any] = dict(settings or {})
                for override in combination:
                    own = merge(own, _nested(override))
                conditions[name] = own
                origin[name] = str(base)
        document = {
            "description": f"{path.name} x --grid " + " x ".join(f"{a.key}" for a in axes),
            "extends": str(path),
            "conditions": conditions,
        }
        return cls(document, origin)

    def text(self, command: str | None) -> str:
        head = f"# Written by sweep ({command or 'sweep --grid'}): the conditions crossed with the grid.\n"
        body: str = yaml.safe_dump(self.document, sort_keys=False, default_flow_style=None)
        return head + body

    def load(self, stem: str, overrides: Sequence[str]) -> Experiment:
        """The crossed experiment validated, from a scratch copy (nothing is written to RUN_DIR yet)."""
        with tempfile.TemporaryDirectory(prefix="ephem-grid-") as scratch:
            path = Path(scratch) / f"{stem}.yaml"
            path.write_text(self.text(None), encoding="utf-8")
            return load_experiment(path, overrides)

    def write(self, run_dir: Path, stem: str, command: str | None) -> Path:
        path = run_dir / GRID_DIR / f"{stem}.yaml"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.text(command), encoding="utf-8")
        return path


def parse_seeds(text: str) -> list[int]:
    """``--seeds 1,2,5`` or ``1-10`` or ``1-3,7``: the seeds in the order given, each once."""
    seeds: list[int] = []
    seen: set[int] = set()
    for part in (p.strip() for p in text.split(",")):
        match = re.fullmatch(r"(\d+)(?:\s*(?:-|\.\.)\s*(\d+))?", part)
        if not match:
            raise ConfigError(f"--seeds {text}: {part!r} is not a seed or a range (e.g. --seeds 1,2,5 or 1-10)")
        low = int(match.group(1))
        high = int(match.group(2)) if match.group(2) is not None else low
        if high < low:
            raise ConfigError(f"--seeds {text}: the range {part} runs backwards")
        if len(seeds) + high - low + 1 > MAX_SEEDS:
            raise ConfigError(f"--seeds {text}: more than {MAX_SEEDS} seeds")
        seeds += [s for s in range(low, high + 1) if s not in seen]
        seen.update(range(low, high + 1))
    return seeds
