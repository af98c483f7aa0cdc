"""Experiment files: YAML conditions, merged along ``extends:``, validated once into trial specs.

An experiment file (``config/*.yaml``) may extend another and names its
conditions; each condition overrides any part of the merged settings::

    extends: defaults.yaml          # relative to the file that says it
    trial: {trials: 10, base_seed: 1}
    conditions:
      T1K: {brain: {memory_duration: 1000}}
      BL:  {trial: {robots: {I: 0, M: 50}}}

Sections: ``world`` (:class:`~ephem_core.config.world.WorldConfig`),
``brain`` (:class:`~ephem_core.config.brain.BrainConfig`) and ``trial``
(:class:`~ephem_core.config.trial.TrialConfig`); whatever no file sets takes
the model's default (docs/parameters.md). A file without ``conditions:`` has
one condition, named ``default``. ``--set`` overrides
(:mod:`ephem_core.config.overrides`) apply last.
"""

from __future__ import annotations

import copy
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ephem_core.config.brain import BrainConfig
from ephem_core.config.loading import read_config_file
from ephem_core.config.overrides import SECTION_CLASSES, Override, parse_overrides
from ephem_core.config.params import did_you_mean, settable, unknown_hint
from ephem_core.config.trial import MAX_ITERATIONS, MAX_SEED, TrialConfig, TrialSpec, brain_config, trial_config, world_config
from ephem_core.config.world import WorldConfig
from ephem_core.errors import ConfigError

__all__ = ["DEFAULT_CONDITION", "Condition", "Experiment", "load_experiment", "merge"]

SECTIONS = ("extends", "description", "world", "brain", "trial", "conditions")
SETTINGS = ("world", "brain", "trial")
DEFAULT_CONDITION = "default"
MAX_EXTENDS = 20
# A condition names folders (RUN_DIR/<condition>/<condition>_trialNN): no path separators, no "..".
CONDITION_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")


@dataclass(frozen=True)
class Condition:
    """One condition's validated settings."""

    name: str
    world: WorldConfig
    brain: BrainConfig
    trial: TrialConfig


@dataclass(frozen=True)
class Experiment:
    """An experiment file with what it extends and the ``--set`` overrides, every condition validated."""

    name: str  # the file's stem: the experiment's name in bags
    path: Path
    conditions: dict[str, Condition]
    named_conditions: bool = True  # False: the file has no conditions: section, its one condition is "default"

    def where(self, condition: str) -> str:
        """How messages name a condition of this file."""
        return _condition_prefix(self.path, condition, self.named_conditions)

    def condition_names(self) -> list[str]:
        return list(self.conditions)

    def condition(self, name: str | None) -> Condition:
        """The named condition, or the first one for None."""
        if name is None:
            return next(iter(self.conditions.values()))
        if name not in self.conditions:
            raise ConfigError(f"unknown condition {name!r} in {self.path.name}{did_you_mean(name, list(self.conditions))}"
                              f" (known: {', '.join(self.conditions)})")
        return self.conditions[name]

    def trials(self, condition: str) -> int:
        return self.condition(condition).trial.trials

    def spec(self, condition: str | None, trial: int = 0, iterations: int | None = None) -> TrialSpec:
        """The spec of ``condition``'s trial ``trial`` (0-based); None: the first condition."""
        c = self.condition(condition)
        if isinstance(trial, bool) or not isinstance(trial, int) or trial < 0:
            raise ConfigError(f"--trial: must be an integer >= 0, got {trial!r}")
        if c.trial.base_seed + trial > MAX_SEED:  # the seed is a 64-bit integer (numpy's SeedSequence, the bag)
            raise ConfigError(f"--trial: must be <= {MAX_SEED - c.trial.base_seed} (seed = base_seed + trial "
                              f"must fit in 64 bits), got {trial!r}")
        if iterations is not None and (isinstance(iterations, bool) or not isinstance(iterations, int)
                                       or not 0 < iterations <= MAX_ITERATIONS):
            raise ConfigError(f"--iterations: must be an integer in 1..{MAX_ITERATIONS}, got {iterations!r}")
        try:
            return TrialSpec(self.name, c.name, trial, c.trial.base_seed + trial, iterations or c.trial.iterations,
                             c.trial.kinds, c.world, c.brain, c.trial.stop_at_delivered)
        except ConfigError as error:
            raise ConfigError(f"{self.where(c.name)}: {error}") from None

    def all_specs(self, conditions: Sequence[str] | None = None, trials: int | None = None,
                  iterations: int | None = None) -> list[TrialSpec]:
        names = list(conditions or self.condition_names())
        return [self.spec(name, t, iterations)
                for name in names for t in range(trials if trials is not None else self.trials(name))]


def merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """Deep merge: mappings merge key by key, anything else replaces."""
    out = copy.deepcopy(dict(base))
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def load_experiment(path: str | Path, overrides: Sequence[str] | Sequence[Override] | None = None) -> Experiment:
    """Read and validate an experiment file and what it extends, with ``--set`` overrides, every condition."""
    given = Path(os.path.abspath(path))  # not resolved: extends is relative to the file as named
    parsed = tuple(o if isinstance(o, Override) else parse_overrides([o])[0] for o in overrides or ())
    merged, data = _merged_settings(given, ())
    raw_conditions = data.get("conditions") or {DEFAULT_CONDITION: {}}
    for o in parsed:
        if o.condition is not None and o.condition not in raw_conditions:
            raise ConfigError(f"--set {o.text}: unknown condition {o.condition!r} in {given.name}"
                              f"{did_you_mean(o.condition, [str(n) for n in raw_conditions])}")
    conditions: dict[str, Condition] = {}
    for name, own in raw_conditions.items():
        name = _condition_name(name, given)
        own = own or {}
        if not isinstance(own, Mapping):
            raise ConfigError(f"{given}: conditions.{name}: must be a mapping of sections (world, brain, trial)")
        _check_sections(own, f"{given}: conditions.{name}.")
        settings = merge(merged, own)
        for o in parsed:
            if o.condition in (None, name):
                settings = _apply(settings, o)
        conditions[name] = _condition(name, settings, _condition_prefix(given, name, bool(data.get("conditions"))))
    experiment = Experiment(given.stem, given, conditions, bool(data.get("conditions")))
    for name in conditions:
        experiment.spec(name, 0)  # the relations between brain and world
    return experiment


def _condition_prefix(path: Path, name: str, named: bool) -> str:
    if named:
        return f"{path.name}: condition {name}"
    return f"{path.name}: condition {name} (the file has no conditions: section, so its one condition is '{name}')"


def _condition(name: str, settings: Mapping[str, Any], prefix: str) -> Condition:
    trial = trial_config(settings.get("trial", {}), f"{prefix}: trial")
    world = world_config(settings.get("world", {}), len(trial.kinds), f"{prefix}: world")
    brain = brain_config(settings.get("brain", {}), world, f"{prefix}: brain")
    return Condition(name, world, brain, trial)


def _apply(settings: dict[str, Any], override: Override) -> dict[str, Any]:
    out = copy.deepcopy(settings)
    target = out.setdefault(override.section, {})
    for key in override.keys[:-1]:
        target = target.setdefault(key, {})
    target[override.keys[-1]] = copy.deepcopy(override.value)
    return out


def _condition_name(name: Any, path: Path) -> str:
    if isinstance(name, int) and not isinstance(name, bool):
        name = str(name)
    if not isinstance(name, str) or not CONDITION_NAME.fullmatch(name):
        raise ConfigError(f"{path}: conditions: {name!r} is not a valid condition name (letters, digits, _ and -, "
                          "starting with a letter or digit, at most 64; it names the trials' folders)")
    return name


def _check_sections(values: Mapping[str, Any], where: str) -> None:
    """Unknown sections and keys; ``where`` prefixes the dotted key in messages."""
    for section, content in values.items():
        if section not in SETTINGS:
            raise ConfigError(f"{where}{section}: unknown section{did_you_mean(str(section), SETTINGS)} "
                              f"(known: {', '.join(SETTINGS)})")
        if content is None:
            continue
        if not isinstance(content, Mapping):
            raise ConfigError(f"{where}{section}: must be a mapping")
        known = settable(SECTION_CLASSES[section])
        for key in content:
            if key not in known:
                hint = unknown_hint(SECTION_CLASSES[section], str(key))
                raise ConfigError(f"{where}{section}.{key}: unknown parameter{hint}")


def read_file(path: Path) -> dict[str, Any]:
    """One experiment file's own content, its sections and keys checked (not its values)."""
    data = read_config_file(path)
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: must be a mapping at the top level (sections {', '.join(SECTIONS)})")
    for section in data:
        if section not in SECTIONS:
            raise ConfigError(f"{path}: unknown section {section!r}{did_you_mean(str(section), SECTIONS)} "
                              f"(known: {', '.join(SECTIONS)})")
    if "conditions" in data and data["conditions"] is not None and not isinstance(data["conditions"], dict):
        raise ConfigError(f"{path}: conditions: must be a mapping of condition name to settings")
    _check_sections({k: v for k, v in data.items() if k in SETTINGS}, f"{path}: ")
    return data


def _merged_settings(path: Path, seen: tuple[Path, ...]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(settings merged along the ``extends`` chain, this file's own content)."""
    data = read_file(path)
    base: dict[str, Any] = {}
    if "extends" in data:
        extends = data["extends"]
        if not isinstance(extends, str) or not extends:
            raise ConfigError(f"{path}: extends: must be the path of a YAML file, got {extends!r}")
        parent = Path(os.path.abspath(path.parent / os.path.expanduser(extends)))
        chain = (*seen, path)
        if parent.resolve() in {p.resolve() for p in chain}:
            raise ConfigError(f"{path}: extends loops back to {parent}")
        if len(chain) > MAX_EXTENDS:
            raise ConfigError(f"{path}: extends chain longer than {MAX_EXTENDS} files")
        if not parent.exists():
            raise ConfigError(f"{path}: extends: {parent}: no such config file")
        try:
            base, _ = _merged_settings(parent, chain)
        except ConfigError as error:
            raise ConfigError(f"{path}: extends: {error}") from None
    own = {k: v for k, v in data.items() if k in SETTINGS and v is not None}
    return merge(base, own), data
