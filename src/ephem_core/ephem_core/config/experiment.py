"""Experiment files: YAML conditions, merged and validated into per-trial settings.

An experiment file (``config/*.yaml``) names the defaults it extends and its
conditions; each condition overrides any part of the merged settings::

    extends: defaults.yaml          # relative to this file
    trial: {trials: 10, base_seed: 1}
    conditions:
      T1K: {brain: {memory_duration: 1000}}
      BL:  {trial: {robots: {I: 0, M: 50}}}

Sections: ``world`` (validated by ephem_world's WorldConfig), ``brain``
(:class:`~ephem_core.config.brain.BrainConfig`) and ``trial`` (iterations,
robots per kind, trials, base_seed). Trial ``t`` of every condition uses
seed ``base_seed + t``: conditions share initial layouts (common random
numbers), which sharpens comparisons between them.

This module holds what every process of a trial needs (the agents need the
brain settings, the robots and the arena; the world node adds its own
validation on top), so it lives in the lowest package.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import yaml

from ephem_core.arena import ArenaGeometry
from ephem_core.config.brain import BrainConfig
from ephem_core.errors import ConfigError
from ephem_core.domain import KINDS

SECTIONS = ("extends", "description", "world", "brain", "trial", "conditions")
SETTINGS = ("world", "brain", "trial")
TRIAL_KEYS = ("iterations", "stop_at_delivered", "robots", "trials", "base_seed")
ARENA_KEYS = ("arena_width", "arena_height", "zone_size")


@dataclass(frozen=True)
class TrialSettings:
    """The validated parts of one trial that do not need the world package."""

    experiment: str
    condition: str
    trial: int
    seed: int
    iterations: int
    kinds: tuple[str, ...]  # kind of robot_0, robot_1, ...
    brain: BrainConfig
    arena: ArenaGeometry
    world_values: dict[str, Any]  # the raw world section, validated by ephem_world
    # KT-BT's "Target % Stop": the trial ends at the first multiple of 100
    # iterations at which this percentage of the targets is delivered
    # (`iterations` stays the maximum); None: it runs all `iterations`.
    stop_at_delivered: float | None = None

    @property
    def robot_names(self) -> list[str]:
        return [f"robot_{i}" for i in range(len(self.kinds))]

    @property
    def name(self) -> str:
        """The trial's name, e.g. ``T1K_trial03``: its bag's folder name."""
        return f"{self.condition}_trial{self.trial:02d}"

    def to_dict(self) -> dict[str, Any]:
        """Plain data that recreates this trial (bag metadata); :meth:`from_dict` inverts it."""
        return {
            "experiment": self.experiment,
            "condition": self.condition,
            "trial": self.trial,
            "seed": self.seed,
            "iterations": self.iterations,
            "kinds": "".join(self.kinds),
            "world": {**self.world_values, "n_robots": len(self.kinds)},
            "brain": asdict(self.brain),
            "stop_at_delivered": self.stop_at_delivered,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrialSettings:
        try:
            world_values = {k: v for k, v in dict(data["world"]).items() if k != "n_robots"}
            defaults = ArenaGeometry()
            arena = ArenaGeometry(
                float(world_values.get("arena_width", defaults.width)),
                float(world_values.get("arena_height", defaults.height)),
                float(world_values.get("zone_size", defaults.zone_size)),
            )
            kinds = tuple(str(data["kinds"]))
            for kind in kinds:
                if kind not in KINDS:
                    raise ConfigError(f"trial metadata: unknown robot kind {kind!r}")
            return cls(
                str(data["experiment"]), str(data["condition"]), int(data["trial"]), int(data["seed"]),
                int(data["iterations"]), kinds, BrainConfig.from_dict(dict(data["brain"])), arena, world_values,
                stop_percentage(data.get("stop_at_delivered"), "trial metadata: stop_at_delivered"),
            )
        except (KeyError, TypeError, ValueError) as error:
            raise ConfigError(f"trial metadata: missing or bad field ({error})") from None


@dataclass(frozen=True)
class ExperimentFile:
    name: str
    path: Path
    conditions: dict[str, dict[str, Any]]  # merged settings per condition

    def condition_names(self) -> list[str]:
        return list(self.conditions)

    def settings_of(self, condition: str) -> dict[str, Any]:
        if condition not in self.conditions:
            raise ConfigError(
                f"unknown condition {condition!r} in {self.path.name} (known: {', '.join(self.conditions)})"
            )
        return self.conditions[condition]

    def trials(self, condition: str) -> int:
        value = self.settings_of(condition)["trial"].get("trials", 1)
        return positive_int(value, f"{self.path.name}: {condition}: trial.trials")

    def trial_settings(self, condition: str, trial: int, iterations: int | None = None) -> TrialSettings:
        settings = self.settings_of(condition)
        prefix = f"{self.path.name}: {condition}"
        t = settings["trial"]
        kinds = robot_kinds(t.get("robots", {}), f"{prefix}: trial.robots")
        brain = BrainConfig.from_dict(settings.get("brain", {}), prefix=f"{prefix}: brain")
        world_values = dict(settings.get("world", {}))
        arena_values = {k: world_values[k] for k in ARENA_KEYS if k in world_values}
        defaults = ArenaGeometry()
        try:
            arena = ArenaGeometry(
                float(arena_values.get("arena_width", defaults.width)),
                float(arena_values.get("arena_height", defaults.height)),
                float(arena_values.get("zone_size", defaults.zone_size)),
            )
        except (TypeError, ValueError):
            raise ConfigError(f"{prefix}: world: arena_width, arena_height and zone_size must be numbers") from None
        n_iter = positive_int(t.get("iterations", 20000), f"{prefix}: trial.iterations")
        if iterations is not None:
            n_iter = positive_int(iterations, "--iterations")
        base_seed = t.get("base_seed", 1)
        if isinstance(base_seed, bool) or not isinstance(base_seed, int) or base_seed < 0:
            raise ConfigError(f"{prefix}: trial.base_seed: must be an integer >= 0, got {base_seed!r}")
        if isinstance(trial, bool) or not isinstance(trial, int) or trial < 0:
            raise ConfigError(f"--trial: must be an integer >= 0, got {trial!r}")
        stop = stop_percentage(t.get("stop_at_delivered"), f"{prefix}: trial.stop_at_delivered")
        return TrialSettings(self.name, condition, trial, base_seed + trial, n_iter, kinds, brain, arena, world_values,
                             stop)


def stop_percentage(value: Any, name: str) -> float | None:
    """A percentage in (0, 100], or None (no stop condition)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= 100:
        raise ConfigError(f"{name}: must be a percentage in (0, 100] or null, got {value!r}")
    return float(value)


def positive_int(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise ConfigError(f"{name}: must be an integer > 0, got {value!r}")
    return value


def robot_kinds(robots: Any, name: str) -> tuple[str, ...]:
    """Robot kinds in index order: all I robots first, then M, R, G, Y, B."""
    if not isinstance(robots, dict):
        raise ConfigError(f"{name}: must be a mapping of kind to count, e.g. {{I: 45, M: 5}}")
    unknown = [k for k in robots if k not in KINDS]
    if unknown:
        raise ConfigError(f"{name}.{unknown[0]}: unknown robot kind (known: {', '.join(KINDS)})")
    kinds: list[str] = []
    for kind in KINDS:  # fixed order: robot indices never depend on YAML key order
        count = robots.get(kind, 0)
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise ConfigError(f"{name}.{kind}: must be an integer >= 0, got {count!r}")
        kinds += [kind] * count
    if not kinds:
        raise ConfigError(f"{name}: needs at least one robot")
    return tuple(kinds)


def merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """Deep merge: mappings merge key by key, anything else replaces."""
    out = copy.deepcopy(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def read_yaml(path: Path) -> dict[str, Any]:
    """One experiment file's own content, with its sections checked."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such config file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, not a config file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"{path}: cannot read ({error})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ConfigError(f"{path}: not valid YAML ({error})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: must be a mapping at the top level")
    unknown = [k for k in data if k not in SECTIONS]
    if unknown:
        raise ConfigError(f"{path}: unknown section {unknown[0]!r} (known: {', '.join(SECTIONS)})")
    for section in ("world", "brain", "trial", "conditions"):
        if section in data and not isinstance(data[section], dict):
            raise ConfigError(f"{path}: {section}: must be a mapping")
    for key in data.get("trial", {}):
        if key not in TRIAL_KEYS:
            raise ConfigError(f"{path}: trial.{key}: unknown key (known: {', '.join(TRIAL_KEYS)})")
    return data


def _merged_settings(path: Path, seen: tuple[Path, ...]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(settings merged along the `extends` chain, this file's raw content)."""
    data = read_yaml(path)
    base: dict[str, Any] = {}
    if "extends" in data:
        parent = (path.parent / str(data["extends"])).resolve()
        if parent in seen or parent == path:
            raise ConfigError(f"{path}: extends loops back to {parent.name}")
        base, _ = _merged_settings(parent, (*seen, path))
    own = {k: v for k, v in data.items() if k in SETTINGS}
    return merge(base, own), data


def load_experiment_file(path: str | Path) -> ExperimentFile:
    """Read an experiment file (and what it extends); every condition is validated."""
    path = Path(path).resolve()
    merged, data = _merged_settings(path, ())
    conditions_raw = data.get("conditions") or {"default": {}}
    conditions: dict[str, dict[str, Any]] = {}
    for name, override in conditions_raw.items():
        override = override or {}
        if not isinstance(override, dict):
            raise ConfigError(f"{path}: conditions.{name}: must be a mapping")
        bad = [k for k in override if k not in SETTINGS]
        if bad:
            raise ConfigError(f"{path}: conditions.{name}.{bad[0]}: unknown section (world, brain, trial)")
        settings = merge(merged, override)
        settings.setdefault("trial", {})
        conditions[str(name)] = settings
    experiment = ExperimentFile(path.stem, path, conditions)
    for name in conditions:
        experiment.trial_settings(name, 0)
    return experiment
