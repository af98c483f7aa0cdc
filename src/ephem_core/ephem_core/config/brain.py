"""The brain's parameters, with units, defaults and validation.

Durations are in iterations (one iteration = 0.01 s of simulated time),
distances in metres, speeds in m/s and rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from ephem_core.errors import ConfigError

EVICTION_POLICIES = ("oldest", "lru", "reject")
# How robots learn from each other (docs/brain.md, "Learning modes"):
# none  no interaction (the NL floor; ``sharing: false`` is its old name)
# qra   query-response-action: a received subtree serves one encounter, then is dropped
# qru   query-response-update: the asker grafts the answer (KT-BT)
# eu    eavesdrop-update: qru, and a robot that does not know a colour grafts overheard answers too
# ebu   eavesdrop-buffer-update: qru, and overheard answers go to a buffer, grafted on meeting the colour
LEARNING_MODES = ("none", "qra", "qru", "eu", "ebu")


@dataclass(frozen=True, slots=True)
class BrainConfig:
    sharing: bool = True  # False = learning_mode none (the old key; kept consistent with learning_mode)
    learning_mode: str = "qru"  # none | qra | qru | eu | ebu (LEARNING_MODES)
    buffer_duration: int = 2000  # iterations an overheard subtree stays in the ebu buffer
    buffer_size: int = 2  # overheard subtrees (one per colour) the ebu buffer holds at most
    comm_range: float = 5.0  # m, a message is heard only within this distance
    query_timeout: int = 500  # iterations a query stays open (reference logs: ~500)
    # An open, unanswered query is announced again every this many iterations,
    # so a knower that comes within range during its lifetime hears it: the
    # time resolution of "comes within range" (20 iterations: <= 11 cm moved).
    query_repeat_period: int = 20
    memory_duration: int | None = 20000  # iterations a learned subtree is kept; None: for ever
    # Colours a robot knows at most, innate included (the paper's MX): a robot
    # with k innate colours holds at most memory_size - k learned subtrees; None: no limit.
    memory_size: int | None = 4
    # Ask also when the learned memory is full (a graft then evicts by
    # `eviction`). False, as in the reference: its logs never show a learned
    # subtree replaced (learned colours == responses on every row).
    ask_when_full: bool = False
    eviction: str = "oldest"  # oldest | lru | reject, when memory is full
    check_period: int = 100  # iterations between memory-manager checks
    cruise_speed: float = 1.0  # m/s, forward speed when walking or approaching
    max_turn: float = 3.0  # rad/s, turn-rate limit used when steering
    walk_turn_period: int = 100  # iterations between random-walk heading changes
    avoid_distance: float = 0.4  # m, another robot closer than this ahead is sidestepped
    # Steps of sidestepping in a row after which robots ahead are ignored for
    # as many steps (robots pass through each other): bounds any hold-up.
    avoid_patience: int = 200
    wall_margin: float = 0.5  # m, the walk turns back this far from a wall
    deliver_radius: float = 0.75  # m, drop once this close to the zone centre
    pick_reach: float = 0.25  # m, command a pick this close (kept below the world's reach)
    # Fault injection (docs/robustness.md): fractions of heard knowledge
    # messages each robot drops, or delays by 1..max_delay steps.
    link_loss: float = 0.0
    link_delay: float = 0.0
    link_max_delay: int = 50  # iterations

    def __post_init__(self) -> None:
        # One fact, two names: sharing false is learning mode none, and back.
        if not self.sharing:
            object.__setattr__(self, "learning_mode", "none")
        elif self.learning_mode == "none":
            object.__setattr__(self, "sharing", False)

    @classmethod
    def from_dict(cls, values: dict[str, Any], prefix: str = "brain") -> BrainConfig:
        if isinstance(values, dict) and values.get("sharing") is False and values.get("learning_mode", "none") != "none":
            raise ConfigError(
                f"{prefix}.sharing: false means learning_mode none, but learning_mode is "
                f"{values['learning_mode']!r}; drop sharing (learning_mode replaces it)"
            )
        return build_config(cls, values, prefix, _check_brain)


def _check_brain(c: BrainConfig, prefix: str) -> None:
    positive = ("comm_range", "query_timeout", "query_repeat_period",
                "check_period", "avoid_patience", "buffer_duration", "buffer_size", "cruise_speed", "max_turn",
                "walk_turn_period",
                "deliver_radius", "pick_reach")
    for name in positive:
        if getattr(c, name) <= 0:
            raise ConfigError(f"{prefix}.{name}: must be > 0, got {getattr(c, name)!r}")
    for name in ("memory_duration", "memory_size"):
        value = getattr(c, name)
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value <= 0):
            raise ConfigError(f"{prefix}.{name}: must be an integer > 0 or null (no limit), got {value!r}")
    for name in ("link_loss", "link_delay"):
        if not 0.0 <= getattr(c, name) <= 1.0:
            raise ConfigError(f"{prefix}.{name}: must be a fraction in [0, 1], got {getattr(c, name)!r}")
    if c.link_loss + c.link_delay > 1.0:
        raise ConfigError(f"{prefix}.link_loss + link_delay: must be <= 1, got {c.link_loss + c.link_delay}")
    if c.link_max_delay < 1:
        raise ConfigError(f"{prefix}.link_max_delay: must be >= 1, got {c.link_max_delay}")
    for name in ("avoid_distance", "wall_margin"):
        if getattr(c, name) < 0:
            raise ConfigError(f"{prefix}.{name}: must be >= 0, got {getattr(c, name)!r}")
    if c.learning_mode not in LEARNING_MODES:
        raise ConfigError(
            f"{prefix}.learning_mode: must be one of {', '.join(LEARNING_MODES)}, got {c.learning_mode!r}"
        )
    if c.eviction not in EVICTION_POLICIES:
        raise ConfigError(
            f"{prefix}.eviction: must be one of {', '.join(EVICTION_POLICIES)}, got {c.eviction!r}"
        )


def build_config(cls: Any, values: dict[str, Any], prefix: str, check: Any = None) -> Any:
    """Build a frozen config dataclass from a mapping, naming any bad key.

    Unknown keys and wrong types are errors; ints are accepted for floats.
    """
    if values is None:
        values = {}
    if not isinstance(values, dict):
        raise ConfigError(f"{prefix}: must be a mapping, got {type(values).__name__}")
    known = {f.name: f for f in fields(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in values.items():
        if key not in known:
            raise ConfigError(f"{prefix}.{key}: unknown parameter (known: {', '.join(known)})")
        kwargs[key] = _coerce(f"{prefix}.{key}", known[key].type, value)
    config = cls(**kwargs)
    if check is not None:
        check(config, prefix)
    return config


def _coerce(name: str, type_name: Any, value: Any) -> Any:
    expected = type_name if isinstance(type_name, str) else type_name.__name__
    if expected == "bool":
        if isinstance(value, bool):
            return value
    elif expected == "int":
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif expected == "float":
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if value != value or value in (float("inf"), float("-inf")):
                raise ConfigError(f"{name}: must be a finite number, got {value!r}")
            return float(value)
    elif expected == "str":
        if isinstance(value, str):
            return value
    else:
        return value
    raise ConfigError(f"{name}: must be {expected}, got {type(value).__name__} {value!r}")
