"""World parameters: one frozen dataclass with units, defaults and validation.

Geometry
--------
The arena is the rectangle ``[0, arena_width] x [0, arena_height]`` (metres),
x to the right, y up. Each colour owns a square zone of side ``zone_size`` at
one corner:

=========  ==========  ==========================================
colour     corner      bounds ``(x0, y0, x1, y1)``
=========  ==========  ==========================================
RED    0   ``(0, 0)``  ``(0, 0, z, z)``
GREEN  1   ``(W, 0)``  ``(W - z, 0, W, z)``
YELLOW 2   ``(W, H)``  ``(W - z, H - z, W, H)``
BLUE   3   ``(0, H)``  ``(0, H - z, z, H)``
=========  ==========  ==========================================

A point is *in* a zone when it lies in the closed square. Zones may touch
(``2 z == min(W, H)``) but not overlap.

Validation
----------
:meth:`WorldConfig.from_dict` checks every key of a mapping (typically the
``world:`` section of a YAML file): unknown keys, wrong types, non-positive
or non-finite values, overlapping zones, zones too small for a robot to
enter, too many robots for the free area, negative target counts. Every
error is a :class:`~ephem_core.errors.ConfigError` whose message starts with
the dotted key, e.g. ``world.sensing_range: must be > 0, got -1``. Direct
construction runs the same value checks.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

from ephem_core.arena import ArenaGeometry
from ephem_core.errors import ConfigError

_FLOAT_KEYS = (
    "arena_width",
    "arena_height",
    "zone_size",
    "dt",
    "max_speed",
    "max_turn",
    "robot_radius",
    "sensing_range",
    "reach",
)
_INT_KEYS = ("n_robots", "state_period")


@dataclass(frozen=True, slots=True)
class WorldConfig:
    """Parameters of the arena, the robots' bodies and the targets.

    Attributes (unit, default):
        arena_width: x extent of the arena [m], 20.
        arena_height: y extent of the arena [m], 20.
        zone_size: side of the square colour zone at each corner [m], 3.
        dt: simulated time per iteration [s], 0.01.
        max_speed: forward speed limit [m/s], 1.0 (commands are clipped to
            ``[0, max_speed]``; robots do not reverse).
        max_turn: turn-rate limit [rad/s], 3.0 (clipped to ``[-max_turn, max_turn]``).
        robot_radius: body radius [m], 0.15; used for walls and collisions.
        sensing_range: centre-to-centre range at which free targets and other
            robots are seen [m], 2.0.
        reach: centre-to-centre distance within which a free target can be
            picked up [m], 0.3.
        target_counts: targets of each colour (R, G, Y, B), (25, 25, 25, 25).
        n_robots: number of robots, 50.
        state_period: a ``WorldState`` is published every this many
            iterations, 100.
    """

    arena_width: float = 20.0
    arena_height: float = 20.0
    zone_size: float = 3.0
    dt: float = 0.01
    max_speed: float = 1.0
    max_turn: float = 3.0
    robot_radius: float = 0.15
    sensing_range: float = 2.0
    reach: float = 0.3
    target_counts: tuple[int, int, int, int] = (25, 25, 25, 25)
    n_robots: int = 50
    state_period: int = 100

    def __post_init__(self) -> None:
        _check_values({f.name: getattr(self, f.name) for f in fields(self)}, "world")

    # ------------------------------------------------------------------ load

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], prefix: str = "world") -> WorldConfig:
        """Build a config from a mapping; missing keys take their defaults.

        ``prefix`` is the dotted path of the mapping, used in error messages.
        Integers are accepted for float keys; booleans never are.
        Raises ConfigError naming the first bad key.
        """
        if not isinstance(data, Mapping):
            raise ConfigError(f"{prefix}: must be a mapping, got {type(data).__name__}")
        known = {f.name for f in fields(cls)}
        for key in data:
            if key not in known:
                raise ConfigError(
                    f"{prefix}.{key}: unknown key (known: {', '.join(sorted(known))})"
                )
        values: dict[str, Any] = {f.name: getattr(_DEFAULTS, f.name) for f in fields(cls)}
        for key, raw in data.items():
            values[key] = _coerce(key, raw, prefix)
        _check_values(values, prefix)
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form (lists for tuples), e.g. for bag metadata; ``from_dict`` inverts it."""
        out = asdict(self)
        out["target_counts"] = list(self.target_counts)
        return out

    # -------------------------------------------------------------- geometry

    @property
    def n_targets(self) -> int:
        return sum(self.target_counts)

    # Zone geometry has one definition, ephem_core.arena.ArenaGeometry,
    # shared with the brains (whose innate subtrees head for the zone centres).
    def zone_bounds(self, colour: int) -> tuple[float, float, float, float]:
        """``(x0, y0, x1, y1)`` of the colour's zone square [m]."""
        return self.arena.zone_bounds(colour)

    def zone_centre(self, colour: int) -> tuple[float, float]:
        """Centre ``(x, y)`` of the colour's zone [m]."""
        return self.arena.zone_centre(colour)

    def in_zone(self, colour: int, x: float, y: float) -> bool:
        """True when ``(x, y)`` lies in the closed zone square of ``colour``."""
        return self.arena.in_zone(colour, x, y)

    @property
    def arena(self) -> ArenaGeometry:
        """The same rectangle and zones as the brain's ``ArenaGeometry``."""
        return ArenaGeometry(self.arena_width, self.arena_height, self.zone_size)

    @property
    def free_area(self) -> float:
        """Arena area outside the four zones [m^2]."""
        return self.arena_width * self.arena_height - 4.0 * self.zone_size**2


def _coerce(key: str, raw: Any, prefix: str) -> Any:
    name = f"{prefix}.{key}"
    if key in _FLOAT_KEYS:
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise ConfigError(f"{name}: must be a number, got {type(raw).__name__} {raw!r}")
        return float(raw)
    if key in _INT_KEYS:
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise ConfigError(f"{name}: must be an integer, got {type(raw).__name__} {raw!r}")
        return raw
    if key == "target_counts":
        if isinstance(raw, (str, bytes)) or not isinstance(raw, (list, tuple)) or len(raw) != 4:
            raise ConfigError(f"{name}: must be a list of 4 integers (R, G, Y, B), got {raw!r}")
        for i, count in enumerate(raw):
            if isinstance(count, bool) or not isinstance(count, int):
                raise ConfigError(
                    f"{name}[{i}]: must be an integer, got {type(count).__name__} {count!r}"
                )
        return tuple(raw)
    raise AssertionError(key)  # pragma: no cover - from_dict filters unknown keys


def _check_values(v: dict[str, Any], prefix: str) -> None:
    def fail(key: str, message: str) -> None:
        raise ConfigError(f"{prefix}.{key}: {message}")

    for key in _FLOAT_KEYS:
        value = v[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            fail(key, f"must be a number, got {type(value).__name__} {value!r}")
        if not math.isfinite(value):
            fail(key, f"must be finite, got {value}")
        if value <= 0:
            fail(key, f"must be > 0, got {value:g}")
    for key in _INT_KEYS:
        value = v[key]
        if isinstance(value, bool) or not isinstance(value, int):
            fail(key, f"must be an integer, got {type(value).__name__} {value!r}")
        if value <= 0:
            fail(key, f"must be > 0, got {value}")
    counts = v["target_counts"]
    if not isinstance(counts, tuple) or len(counts) != 4:
        fail("target_counts", f"must be 4 integers (R, G, Y, B), got {counts!r}")
    for i, count in enumerate(counts):
        if isinstance(count, bool) or not isinstance(count, int):
            fail(f"target_counts[{i}]", f"must be an integer, got {count!r}")
        if count < 0:
            fail(f"target_counts[{i}]", f"must be >= 0, got {count}")

    w, h, z, r = v["arena_width"], v["arena_height"], v["zone_size"], v["robot_radius"]
    if 2 * z > min(w, h):
        fail(
            "zone_size",
            f"zones overlap: 2 * {z:g} > min(arena_width, arena_height) = {min(w, h):g}",
        )
    if z <= r:
        fail("zone_size", f"must be > robot_radius ({r:g}) so a robot can enter, got {z:g}")
    free = w * h - 4 * z * z
    needed = v["n_robots"] * math.pi * r * r
    if needed > 0.5 * free:
        fail(
            "n_robots",
            f"{v['n_robots']} robots of radius {r:g} m cover {needed:.4g} m^2, "
            f"more than half the free area ({free:.4g} m^2)",
        )


_DEFAULTS = WorldConfig()
