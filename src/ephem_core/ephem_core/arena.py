"""Arena geometry shared by the world and the brains: the rectangle and its colour zones.

The arena is [0, width] x [0, height] metres. Each colour's zone is a square of
side ``zone_size`` in one corner: RED at (0, 0), GREEN at (width, 0), YELLOW at
(width, height), BLUE at (0, height). The brain needs zone centres for its
innate subtrees and the walls for its random walk; the world needs the zone
squares to decide deliveries. Both use this one definition.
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

    def zone_bounds(self, colour: int) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the zone of ``colour``."""
        s, w, h = self.zone_size, self.width, self.height
        if colour == RED:
            return (0.0, 0.0, s, s)
        if colour == GREEN:
            return (w - s, 0.0, w, s)
        if colour == YELLOW:
            return (w - s, h - s, w, h)
        if colour == BLUE:
            return (0.0, h - s, s, h)
        raise ValueError(f"unknown colour {colour}")

    def zone_centre(self, colour: int) -> tuple[float, float]:
        xmin, ymin, xmax, ymax = self.zone_bounds(colour)
        return ((xmin + xmax) / 2.0, (ymin + ymax) / 2.0)

    def in_zone(self, colour: int, x: float, y: float) -> bool:
        xmin, ymin, xmax, ymax = self.zone_bounds(colour)
        return xmin <= x <= xmax and ymin <= y <= ymax
