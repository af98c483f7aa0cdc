"""World parameters: one frozen dataclass with units, defaults and validation.

Geometry
--------
The arena is the rectangle ``[0, arena_width] x [0, arena_height]`` (metres),
x to the right, y up. Each colour owns a square zone of side ``zone_size``
towards one corner, ``zone_margin`` (``m`` below, 0 in this table) from both
walls:

=========  ==========  ==========================================
colour     corner      bounds ``(x0, y0, x1, y1)``
=========  ==========  ==========================================
RED    0   ``(0, 0)``  ``(0, 0, z, z)``
GREEN  1   ``(W, 0)``  ``(W - z, 0, W, z)``
YELLOW 2   ``(W, H)``  ``(W - z, H - z, W, H)``
BLUE   3   ``(0, H)``  ``(0, H - z, z, H)``
=========  ==========  ==========================================

A point is *in* a zone when it lies in the closed square. Zones may touch
(``2 (z + m) == min(W, H)``) but not overlap.

The defaults are the reference simulator's (KTBT-MECHANISMS.md section 6),
with one Unity unit = 1 cm: inner wall faces at +-3980 u, zone centres at
+-2800 u with 1000 u outer squares, robots and targets spawned in the central
[-2000, 2000]^2 u, a 66 u body, 300 u/s, 200 deg/s, one iteration 0.02 s.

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

from ephem_core.arena import ArenaGeometry, reference_obstacles
from ephem_core.config.params import check_fields, param
from ephem_core.errors import ConfigError

__all__ = ["DT", "EARLIER_WORLD", "MAX_SPEED", "MAX_TURN", "WorldConfig"]

DT = 0.02  # s, world.dt's default (KTBT section 6, "Iteration"); bag readers use it for bags that do not say
MAX_SPEED = 3.0  # m/s, world.max_speed's default: 300 u/s (KTBT section 6, "Motion"); the brain drives at it
MAX_TURN = math.radians(200.0)  # rad/s, world.max_turn's default: 200 deg/s (KTBT section 6, "Motion")
_POSITIVE = {"low": 0, "low_open": True}


@dataclass(frozen=True, slots=True)
class WorldConfig:
    """Parameters of the arena, the robots' bodies and the targets (the ``world:`` section)."""

    arena_width: float = param(79.6, "m", "x extent of the arena", **_POSITIVE, high=10_000,
                               note="KTBT section 6, 'Arena': inner wall faces at +-3980 u")
    arena_height: float = param(79.6, "m", "y extent of the arena", **_POSITIVE, high=10_000,
                                note="KTBT section 6, 'Arena'")
    zone_size: float = param(10.0, "m", "side of the square colour zone towards each corner (a delivery counts "
                             "in it)", **_POSITIVE, note="KTBT section 6, 'Zones': the 1000 u outer trigger")
    zone_margin: float = param(6.8, "m", "distance from each of a zone's two nearest walls to its edge", low=0,
                               note="KTBT section 6, 'Zones': centres at +-2800 u, 1180 u from the wall faces")
    spawn_size: float | None = param(40.0, "m", "robots and targets start uniform in this central square "
                                     "(outside the zones; null: the whole arena)", **_POSITIVE,
                                     note="KTBT section 6, 'Placement': [-2000, 2000]^2 u")
    obstacles: bool = param(False, "", "the reference's 16 obstacle walls (ephem_core.arena.REFERENCE_OBSTACLES_U)",
                            note="KTBT section 6, 'Obstacles': off unless obstaclesFlag")
    dt: float = param(DT, "s", "simulated time of one iteration", low=1e-4, high=1.0,
                      note="KTBT section 6, 'Iteration': FixedUpdate 0.02 s")
    max_speed: float = param(
        MAX_SPEED, "m/s", "forward speed limit (commands are clipped to [0, max_speed]); the brain drives at it",
        **_POSITIVE, note="KTBT section 6, 'Motion': maxLinearVelocity 300 u/s")
    max_turn: float = param(MAX_TURN, "rad/s", "turn-rate limit (commands are clipped to [-max_turn, max_turn])",
                            **_POSITIVE, note="KTBT section 6, 'Motion': maxAngularVelocity 200 deg/s")
    robot_radius: float = param(0.33, "m", "body radius, for walls and collisions", **_POSITIVE,
                                note="KTBT section 6, 'Robot': the 66 x 66 u body box, as a disc")
    sensing_range: float = param(
        0.7, "m", "free targets are seen within this centre-to-centre distance", **_POSITIVE,
        note="KTBT section 6, 'Pick-up': the 60 u target sphere overlaps the 20 u cube at <= 70 u")
    robot_sensing_range: float = param(
        1.5, "m", "other robots are seen within this centre-to-centre distance", **_POSITIVE,
        note="KTBT section 6, 'Collision avoidance': two 75 u collision spheres overlap below 150 u")
    reach: float = param(0.7, "m", "a free target this close (centre to centre) can be picked up", **_POSITIVE,
                         note="KTBT section 6, 'Pick-up': a sensed target is picked at once; reach covers the "
                              "sensing range")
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
        """The same rectangle, zones and obstacles as the brain's ``ArenaGeometry``."""
        walls = reference_obstacles(self.arena_width, self.arena_height) if self.obstacles else ()
        return ArenaGeometry(self.arena_width, self.arena_height, self.zone_size, self.zone_margin, walls)

    def spawn_bounds(self) -> tuple[float, float, float, float]:
        """``(x0, y0, x1, y1)`` where robots and targets start [m]."""
        r, w, h = self.robot_radius, self.arena_width, self.arena_height
        if self.spawn_size is None:
            return (r, r, w - r, h - r)
        half = self.spawn_size / 2.0
        return (max(r, w / 2 - half), max(r, h / 2 - half), min(w - r, w / 2 + half), min(h - r, h / 2 + half))

    @property
    def free_area(self) -> float:
        """Arena area outside the four zones [m^2]."""
        return self.arena_width * self.arena_height - 4.0 * self.zone_size**2


def _check_geometry(c: WorldConfig) -> None:
    def fail(key: str, message: str) -> None:
        raise ConfigError(f"world.{key}: {message}")

    w, h, z, r = c.arena_width, c.arena_height, c.zone_size, c.robot_radius
    if 2 * (z + c.zone_margin) > min(w, h):
        fail("zone_size", f"zones overlap: 2 * ({z:g} + zone_margin {c.zone_margin:g}) > "
                          f"min(arena_width, arena_height) = {min(w, h):g}")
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


# ephem's earlier world (a 20 m arena with corner zones, fitted speed and ranges), for comparisons:
# ``dataclasses.replace(WorldConfig(), **EARLIER_WORLD)`` or the same keys in a ``world:`` section.
EARLIER_WORLD: dict[str, object] = {
    "arena_width": 20.0, "arena_height": 20.0, "zone_size": 3.0, "zone_margin": 0.0, "spawn_size": None,
    "dt": 0.01, "max_speed": 0.7, "max_turn": 3.0, "robot_radius": 0.15, "sensing_range": 0.5,
    "robot_sensing_range": 0.5, "reach": 0.3,
}
