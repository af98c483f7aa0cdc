"""How a parameter is declared and checked: unit, default, allowed range and meaning, in one place.

Every parameter of the model is a field of a frozen dataclass (``BrainConfig``,
``WorldConfig``, ``TrialConfig``) declared with :func:`param`. The field's type
annotation is its type, and :class:`Param` (the field's metadata) holds the
unit, the allowed range and the meaning. :func:`build` turns one YAML section
into the dataclass, :func:`check_fields` validates any instance (a direct
construction runs it from ``__post_init__``), and
:mod:`ephem_core.config.reference` renders the table in ``docs/parameters.md``
and ``config/defaults.yaml`` from the same declarations.

A *derived* field (``Param.derived_from``) is no parameter: it cannot be set
in a file; the model copies it from the parameter it names (for instance the
brain drives at ``world.max_speed``).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

from ephem_core.errors import ConfigError

__all__ = ["Param", "ParamInfo", "build", "check_fields", "check_value", "did_you_mean", "param", "parameters",
           "optional_of",
           "settable", "unknown_hint"]

T = TypeVar("T")


@dataclass(frozen=True)
class Param:
    """What a parameter means and which values it allows."""

    unit: str  # e.g. "m", "m/s", "iterations"; "" when dimensionless
    meaning: str
    low: float | None = None  # lower bound, inclusive unless low_open
    high: float | None = None  # upper bound, inclusive
    low_open: bool = False  # True: the value must be > low (not >= low)
    choices: tuple[str, ...] = ()
    derived_from: str = ""  # dotted key this field is copied from; not settable
    note: str = ""  # why the default is what it is (calibration), shown in the docs

    def allowed(self) -> str:
        """The allowed range, as the docs show it."""
        if self.choices:
            return " \\| ".join(self.choices)
        if self.low is None and self.high is None:
            return "any"
        low = "" if self.low is None else f"{'>' if self.low_open else '>='} {self.low:g}"
        high = "" if self.high is None else f"<= {self.high:g}"
        return ", ".join(part for part in (low, high) if part)


def param(default: Any, unit: str, meaning: str, **limits: Any) -> Any:
    """A dataclass field that is a parameter (see :class:`Param` for ``limits``)."""
    return field(default=default, metadata={"param": Param(unit, meaning, **limits)})


@dataclass(frozen=True)
class ParamInfo:
    """One field of a config class, as :func:`parameters` lists it."""

    name: str
    type: Any  # the resolved annotation: bool, int, float, str, tuple[int, ...]
    default: Any
    spec: Param

    @property
    def type_name(self) -> str:
        return _type_name(self.type)


_PARAMETERS: dict[type, tuple[ParamInfo, ...]] = {}


def parameters(cls: type) -> tuple[ParamInfo, ...]:
    """Every declared field of a config class (parameters and derived fields), in declaration order."""
    if cls not in _PARAMETERS:
        _PARAMETERS[cls] = _declared(cls)
    return _PARAMETERS[cls]


def _declared(cls: type) -> tuple[ParamInfo, ...]:
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        spec = f.metadata.get("param")
        if isinstance(spec, Param):
            out.append(ParamInfo(f.name, hints[f.name], f.default, spec))
    return tuple(out)


def settable(cls: type) -> dict[str, ParamInfo]:
    """The fields a file may set, by name."""
    return {p.name: p for p in parameters(cls) if not p.spec.derived_from}


def did_you_mean(word: str, known: Sequence[str]) -> str:
    """``"; did you mean 'x'?"`` for the closest known word, or ``""``."""
    close = difflib.get_close_matches(word, list(known), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def build(cls: type[T], values: Any, prefix: str, **derived: Any) -> T:
    """A config dataclass from one YAML section; missing keys take their defaults.

    ``prefix`` names the section in messages (``"demo.yaml: brain"``);
    ``derived`` gives the derived fields. Unknown keys, wrong types and
    values out of range raise ConfigError naming the key.
    """
    if values is None:
        values = {}
    if not isinstance(values, Mapping):
        raise ConfigError(f"{prefix}: must be a mapping, got {type(values).__name__}")
    known = settable(cls)
    kwargs: dict[str, Any] = {}
    for key, value in values.items():
        if key not in known:
            raise ConfigError(f"{prefix}.{key}: unknown parameter{unknown_hint(cls, str(key))}")
        kwargs[str(key)] = check_value(known[str(key)], value, f"{prefix}.{key}")
    try:
        return cls(**kwargs, **derived)
    except ConfigError as error:
        raise ConfigError(_reprefix(str(error), prefix)) from None


def unknown_hint(cls: type, key: str) -> str:
    """What to say about ``key``, which is not a parameter of ``cls``: a did-you-mean or the known keys."""
    for p in parameters(cls):
        if p.name == key and p.spec.derived_from:
            return f" (it follows {p.spec.derived_from}: set that instead)"
    known = settable(cls)
    hint = did_you_mean(key, list(known))
    return hint or f" (known: {', '.join(known)})"


def _reprefix(message: str, prefix: str) -> str:
    """Messages of ``__post_init__`` name the bare section (``world.x``); give them the full prefix."""
    section = prefix.rsplit(" ", 1)[-1].rsplit(":", 1)[-1]
    if message.startswith(section + "."):
        return prefix + message[len(section):]
    return f"{prefix}: {message}"


def check_value(info: ParamInfo, value: Any, name: str) -> Any:
    """``value`` converted to the parameter's type (ints are accepted for floats) and range-checked."""
    converted = _coerce(info.type, value, name)
    _check_range(info.spec, converted, name)
    return converted


def check_fields(config: Any, section: str) -> None:
    """Check every declared field of a config instance (types and ranges)."""
    for info in parameters(type(config)):
        value = getattr(config, info.name)
        if _coerce(info.type, value, f"{section}.{info.name}") != value:
            raise ConfigError(f"{section}.{info.name}: must be {info.type_name}, got {value!r}")
        _check_range(info.spec, value, f"{section}.{info.name}")


def optional_of(kind: Any) -> Any:
    """``int`` for ``int | None`` (a parameter that may be null), else None."""
    args = typing.get_args(kind)
    if isinstance(kind, types.UnionType) and len(args) == 2 and type(None) in args:
        return next(a for a in args if a is not type(None))
    return None


def _coerce(kind: Any, value: Any, name: str) -> Any:
    inner = optional_of(kind)
    if inner is not None:
        if value is None:
            return None
        try:
            return _coerce(inner, value, name)
        except ConfigError:
            raise ConfigError(f"{name}: must be {_type_name(kind)}, got {type(value).__name__} {value!r}") from None
    if typing.get_origin(kind) is tuple:
        args = typing.get_args(kind)
        if isinstance(value, (list, tuple)) and (Ellipsis in args or len(value) == len(args)):
            return tuple(_coerce(args[0], v, f"{name}[{i}]") for i, v in enumerate(value))
    elif kind in _SCALARS:
        if _SCALARS[kind](value):
            return _finite(value, name) if kind is float else value
    else:  # pragma: no cover - every declared type is listed above
        raise TypeError(f"{name}: unsupported parameter type {kind!r}")
    raise ConfigError(f"{name}: must be {_type_name(kind)}, got {type(value).__name__} {value!r}")


# Which values each scalar type accepts (ints for floats; never a bool for a number).
_SCALARS: dict[Any, Any] = {
    bool: lambda v: isinstance(v, bool),
    int: lambda v: isinstance(v, int) and not isinstance(v, bool),
    float: lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
    str: lambda v: isinstance(v, str),
}


def _finite(value: Any, name: str) -> float:
    if not math.isfinite(value):
        raise ConfigError(f"{name}: must be a finite number, got {value!r}")
    return float(value)


# The largest integer a parameter without a bound of its own may take: what the
# trial's uint32 message fields (steps, sequence numbers) and a C int hold, so
# no value that validates can overflow in the world or the messages.
INT_LIMIT = 2**31 - 1


def _check_range(spec: Param, value: Any, name: str) -> None:
    if spec.choices and value not in spec.choices:
        raise ConfigError(f"{name}: must be one of {', '.join(spec.choices)}, got {value!r}"
                          f"{did_you_mean(str(value), spec.choices)}")
    if value is None:
        return
    items = value if isinstance(value, tuple) else (value,)
    for i, item in enumerate(items):
        where = f"{name}[{i}]" if isinstance(value, tuple) else name
        if isinstance(item, bool) or not isinstance(item, (int, float)):
            continue
        if spec.low is not None and (item <= spec.low if spec.low_open else item < spec.low):
            raise ConfigError(f"{where}: must be {'>' if spec.low_open else '>='} {spec.low:g}, got {item!r}")
        if spec.high is not None and item > spec.high:
            raise ConfigError(f"{where}: must be <= {spec.high:g}, got {item!r}")
        if spec.high is None and isinstance(item, int) and item > INT_LIMIT:
            raise ConfigError(f"{where}: must be <= {INT_LIMIT} (the largest integer the trial's messages carry), "
                              f"got {item!r}")


def _type_name(kind: Any) -> str:
    inner = optional_of(kind)
    if inner is not None:
        return f"{_type_name(inner)} or null"
    if typing.get_origin(kind) is tuple:
        args = typing.get_args(kind)
        items = {int: "integers", float: "numbers"}.get(args[0], "values")
        return f"a list of {items}" if Ellipsis in args else f"a list of {len(args)} {items}"
    return {bool: "true or false", int: "an integer", float: "a number", str: "a string"}.get(kind, str(kind))
