"""``--set key=value`` overrides: dotted keys, values typed by the model.

``--set brain.comm_range=2`` sets a parameter of every condition, after the
file and its condition are merged (so it wins over both);
``--set conditions.T1K.brain.memory_duration=500`` sets it in one condition
only. ``trial.robots.I=10`` sets one kind's count, ``trial.robots={I: 8, M: 2}``
all of them. The text after ``=`` is read as the parameter's type (``true``
or ``false``, an integer, a number, a string, ``[8, 8, 8, 8]``) and checked
against the parameter's range before anything runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import yaml

from ephem_core.config.brain import BrainConfig
from ephem_core.config.params import ParamInfo, check_value, did_you_mean, optional_of, settable
from ephem_core.config.trial import TrialConfig
from ephem_core.config.world import WorldConfig
from ephem_core.domain import KINDS
from ephem_core.errors import ConfigError

__all__ = ["SECTION_CLASSES", "Override", "all_keys", "parse_override", "parse_overrides"]

SECTION_CLASSES: dict[str, type] = {"world": WorldConfig, "brain": BrainConfig, "trial": TrialConfig}


@dataclass(frozen=True)
class Override:
    """One ``--set``: the condition it is limited to (None: all), section, key path and typed value."""

    text: str  # as given, for messages
    condition: str | None
    section: str
    keys: tuple[str, ...]  # ("comm_range",) or ("robots", "I")
    value: Any


def all_keys() -> list[str]:
    """Every dotted key a file or ``--set`` may set."""
    keys = [f"{section}.{name}" for section, cls in SECTION_CLASSES.items() for name in settable(cls)]
    return keys + [f"trial.robots.{kind}" for kind in KINDS]


def parse_overrides(texts: list[str] | tuple[str, ...] | None) -> tuple[Override, ...]:
    return tuple(parse_override(text) for text in texts or ())


def parse_override(text: str) -> Override:
    """``"brain.comm_range=2"`` as an :class:`Override`; ConfigError with a did-you-mean for a bad key."""
    where = f"--set {text}"
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"{where}: expected KEY=VALUE, e.g. --set brain.comm_range=2.0")
    parts = key.split(".")
    condition = None
    if parts[0] == "conditions":
        if len(parts) < 4:
            raise ConfigError(f"{where}: expected conditions.NAME.SECTION.KEY=VALUE")
        condition, parts = parts[1], parts[2:]
    section, keys = parts[0], tuple(parts[1:])
    if section not in SECTION_CLASSES:
        raise ConfigError(f"{where}: unknown section {section!r}{did_you_mean(section, list(SECTION_CLASSES))} "
                          f"(keys look like brain.comm_range, world.dt, trial.robots.I)")
    if not keys:
        raise ConfigError(f"{where}: give a key within {section}, e.g. {section}.{next(iter(settable(SECTION_CLASSES[section])))}")
    known = settable(SECTION_CLASSES[section])
    name = keys[0]
    dotted = f"{section}.{'.'.join(keys)}"
    if name not in known or (len(keys) > 1 and (name, len(keys)) != ("robots", 2)):
        raise ConfigError(f"{where}: unknown parameter {dotted!r}{did_you_mean(dotted, all_keys())} "
                          f"(docs/parameters.md lists them all)")
    info = known[name]
    value = _robots(keys, raw, where) if name == "robots" else check_value(info, _typed(info, raw, where), where)
    return Override(text, condition, section, keys, value)


def _robots(keys: tuple[str, ...], raw: str, where: str) -> Any:
    if len(keys) == 2:
        kind = keys[1]
        if kind not in KINDS:
            raise ConfigError(f"{where}: unknown robot kind {kind!r}{did_you_mean(kind, KINDS)} "
                              f"(known: {', '.join(KINDS)})")
        return _integer(raw, where)
    value = _yaml(raw, where)
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: must be a mapping of kind to count, e.g. trial.robots={{I: 8, M: 2}}")
    return value


def _typed(info: ParamInfo, raw: str, where: str) -> Any:
    text = raw.strip()
    kind = info.type
    inner = optional_of(kind)
    if inner is not None:
        if text.lower() in ("null", "none", "~"):
            return None
        kind = inner
    if kind is bool:
        lowered = text.lower()
        if lowered in ("true", "yes", "on", "1"):
            return True
        if lowered in ("false", "no", "off", "0"):
            return False
        raise ConfigError(f"{where}: must be true or false, got {raw!r}")
    if kind is int:
        return _integer(text, where)
    if kind is float:
        try:
            return float(text)
        except ValueError:
            raise ConfigError(f"{where}: must be a number, got {raw!r}") from None
    if kind is str:
        return text
    value = _yaml(text if text.startswith("[") else f"[{text}]", where)  # a list: "[8, 8, 8, 8]" or "8,8,8,8"
    if not isinstance(value, list):
        raise ConfigError(f"{where}: must be {info.type_name}, got {raw!r}")
    return value


def _integer(text: str, where: str) -> int:
    try:
        return int(text.strip())
    except ValueError:
        raise ConfigError(f"{where}: must be an integer, got {text!r}") from None


def _yaml(text: str, where: str) -> Any:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        raise ConfigError(f"{where}: not a valid value ({text!r})") from None
