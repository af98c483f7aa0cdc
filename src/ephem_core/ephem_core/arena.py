"""Arena geometry shared by the world and the brains: the rectangle, its colour zones, its obstacles.

The arena is [0, width] x [0, height] metres. Each colour's zone is a square of
side ``zone_size`` towards one corner, ``zone_margin`` from both walls: RED
towards (0, 0), GREEN towards (width, 0), YELLOW towards (width, height), BLUE
towards (0, height). The brain needs zone centres for its innate subtrees and
the walls for its random walk; the world needs the zone squares to decide
deliveries. Both use this one definition.

``obstacles`` are straight walls, each ``(x0, y0, x1, y1)`` of its centre line
[m], ``OBSTACLE_THICKNESS`` thick: the reference's 16 (KTBT-MECHANISMS.md
section 6, "Obstacles"), given in Unity units centred on the arena and
converted at 1 u = 1 cm by :func:`reference_obstacles`.
"""

from __future__ import annotations

from dataclasses import dataclass

from ephem_core.messages import BLUE, GREEN, RED, YELLOW


@dataclass(frozen=True, slots=True)
class ArenaGeometry:
    # No defaults here: the world's parameters (ephem_core.config.world) are
    # their one source, and WorldConfig().arena is the default arena.
    width: float
    height: float
    zone_size: float
    zone_margin: float = 0.0  # from each of the two nearest walls to the zone's edge [m]
    obstacles: tuple[tuple[float, float, float, float], ...] = ()

    @property
    def centre(self) -> tuple[float, float]:
        return (self.width / 2.0, self.height / 2.0)

    def zone_bounds(self, colour: int) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the zone of ``colour``."""
        s, m, w, h = self.zone_size, self.zone_margin, self.width, self.height
        if colour == RED:
            return (m, m, m + s, m + s)
        if colour == GREEN:
            return (w - m - s, m, w - m, m + s)
        if colour == YELLOW:
            return (w - m - s, h - m - s, w - m, h - m)
        if colour == BLUE:
            return (m, h - m - s, m + s, h - m)
        raise ValueError(f"unknown colour {colour}")

    def zone_centre(self, colour: int) -> tuple[float, float]:
        xmin, ymin, xmax, ymax = self.zone_bounds(colour)
        return ((xmin + xmax) / 2.0, (ymin + ymax) / 2.0)

    def in_zone(self, colour: int, x: float, y: float) -> bool:
        xmin, ymin, xmax, ymax = self.zone_bounds(colour)
        return xmin <= x <= xmax and ymin <= y <= ymax


OBSTACLE_THICKNESS = 0.4  # m: the reference's wall segments are 40 u thick (KTBT section 6, "Obstacles")
# The reference's 16 obstacle walls, endpoints (x, z) in Unity units about the arena centre (KTBT section 6).
REFERENCE_OBSTACLES_U: tuple[tuple[int, int, int, int], ...] = (
    (2816, 898, 3160, 406), (-826, 398, -886, 2), (-901, 2371, -811, 1981), (1277, -2597, 738, -2860),
    (334, -1148, -206, -1412), (-1930, 708, -2470, 445), (1914, -280, 1375, -543), (-2899, -1677, -3165, -1139),
    (1930, 2472, 1391, 2209), (-1915, 2251, -2454, 1988), (2917, -955, 2417, -625), (-610, -2555, -1110, -2225),
    (-1819, -1531, -2319, -1201), (292, 1254, -108, 1261), (1193, -28, 959, 524), (-3316, -3268, -3328, -2296),
)


def reference_obstacles(width: float, height: float) -> tuple[tuple[float, float, float, float], ...]:
    """The reference's 16 walls in arena coordinates [m].

    1 u = 1 cm about the arena's centre, turned by 180 degrees: the
    reference's zones R (+, +), G (-, +), Y (-, -), B (+, -) then land on
    ephem's RED, GREEN, YELLOW and BLUE corners, so each wall keeps its place
    relative to the zones.
    """
    cx, cy = width / 2.0, height / 2.0
    return tuple((cx - x0 / 100.0, cy - y0 / 100.0, cx - x1 / 100.0, cy - y1 / 100.0)
                 for x0, y0, x1, y1 in REFERENCE_OBSTACLES_U)
