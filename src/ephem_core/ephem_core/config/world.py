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
Every field is declared with its unit, default and allowed range
(:func:`ephem_core.config.params.param`); a construction checks them and the
relations between them (zones that overlap, zones too small for a robot,
too many robots for the free area, a step longer than the pick-up reach).
Every error is a :class:`~ephem_core.errors.ConfigError` whose message starts
with the dotted key, e.g. ``world.sensing_range: must be > 0, got -1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ephem_core.arena import ArenaGeometry
from ephem_core.config.params import check_fields, param
from ephem_core.errors import ConfigError

__all__ = ["DT", "MAX_SPEED", "MAX_TURN", "WorldConfig"]

DT = 0.01  # s, world.dt's default (bag readers use it for bags that do not say)
MAX_SPEED = 0.7  # m/s, world.max_speed's default; the brain drives at it (BrainConfig.cruise_speed)
MAX_TURN = 3.0  # rad/s, world.max_turn's default; the brain steers within it (BrainConfig.max_turn)
_POSITIVE = {"low": 0, "low_open": True}


@dataclass(frozen=True, slots=True)
class WorldConfig:
    """Parameters of the arena, the robots' bodies and the targets (the ``world:`` section)."""

    arena_width: float = param(20.0, "m", "x extent of the arena", **_POSITIVE, high=10_000)
    arena_height: float = param(20.0, "m", "y extent of the arena", **_POSITIVE, high=10_000)
    zone_size: float = param(3.0, "m", "side of the square colour zone in each corner", **_POSITIVE)
    dt: float = param(DT, "s", "simulated time of one iteration", low=1e-4, high=1.0)
    max_speed: float = param(
        MAX_SPEED, "m/s", "forward speed limit (commands are clipped to [0, max_speed]); the brain drives at it",
        **_POSITIVE,
        note="calibrated (was 0.55; docs/calibration.md): scales every time ~1/v and the rate of sightings, "
             "i.e. of queries, ~v (0.65 -> 0.7 m/s at 0.4 m sensing: EL 90 % 13000 -> 12175)")
    max_turn: float = param(MAX_TURN, "rad/s", "turn-rate limit (commands are clipped to [-max_turn, max_turn])",
                            **_POSITIVE)
    robot_radius: float = param(0.15, "m", "body radius, for walls and collisions", **_POSITIVE)
    sensing_range: float = param(
        0.5, "m", "free targets and other robots are seen within this centre-to-centre distance", **_POSITIVE,
        note="calibrated (was 3.0): a robot asks when it sees an unknown colour, so this sets the query rate: "
             "the reference's 25 I robots ask 4 times in the first 100 iterations and 67 times by 12700, as "
             "robots that see targets within ~0.5 m do (0.9 m: 104 queries, 3 m: 112); it also sets NL's search "
             "(0.4 m: NL 50 % +40 %, 0.9 m: +13 %)")
    reach: float = param(0.3, "m", "a free target this close (centre to centre) can be picked up", **_POSITIVE)
    target_counts: tuple[int, int, int, int] = param((25, 25, 25, 25), "targets",
                                                     "targets of each colour: red, green, yellow, blue",
                                                     low=0, high=100_000)
    state_period: int = param(100, "iterations", "a WorldState (and a metrics row) is published this often",
                              low=1)
    n_robots: int = param(50, "robots", "number of robots", low=1, derived_from="trial.robots")

    def __post_init__(self) -> None:
        check_fields(self, "world")
        _check_geometry(self)

    def to_dict(self) -> dict[str, object]:
        """Every field as plain data, lists for tuples (n_robots too, for readers of bag metadata)."""
        return {f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v for f in fields(self)}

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


def _check_geometry(c: WorldConfig) -> None:
    def fail(key: str, message: str) -> None:
        raise ConfigError(f"world.{key}: {message}")

    w, h, z, r = c.arena_width, c.arena_height, c.zone_size, c.robot_radius
    if 2 * z > min(w, h):
        fail("zone_size", f"zones overlap: 2 * {z:g} > min(arena_width, arena_height) = {min(w, h):g}")
    if z <= r:
        fail("zone_size", f"must be > robot_radius ({r:g}) so a robot can enter, got {z:g}")
    free = w * h - 4 * z * z
    needed = c.n_robots * math.pi * r * r
    if needed > 0.5 * free:
        fail("n_robots", f"{c.n_robots} robots of radius {r:g} m cover {needed:.4g} m^2, "
                         f"more than half the free area ({free:.4g} m^2)")
    if c.max_speed * c.dt >= c.reach:
        fail("dt", f"a robot at max_speed moves {c.max_speed * c.dt:g} m in one iteration of {c.dt:g} s, "
                   f"not less than reach ({c.reach:g} m): it could pass a target without seeing it in reach")
