"""What a robot's collision sphere feels: the summed push of robots and walls (KTBT-MECHANISMS.md section 6).

The reference's collision sensor lists the colliders within its 75 u
sphere: other robots (their spheres overlap below 150 u) and wall segments.
Avoidance heads 70-79 degrees left of the sum of (own position - other's)
over that list (``ephem_agent.behaviours.Avoid``, motion ``reference``).
Pure geometry, no py_trees.
"""

from __future__ import annotations

import math

from ephem_core.arena import OBSTACLE_THICKNESS, ArenaGeometry
from ephem_core.messages import Observation


def repulsion(obs: Observation, robot_limit: float, wall_limit: float,
              arena: ArenaGeometry) -> tuple[float, float] | None:
    """Sum of (own position - other's) over robots within ``robot_limit`` and walls within ``wall_limit``.

    None when nothing is that close. A wall counts as the point of its
    centre line nearest the robot (the reference sums the positions of the
    200 u wall segments its sphere touches; ephem takes the nearest point of
    the wall instead). Arena walls are 40 u thick like the obstacles.
    """
    sx = sy = 0.0
    found = False
    xy = obs.robot_xy
    for i in range(0, len(xy), 2):
        dx, dy = obs.x - xy[i], obs.y - xy[i + 1]
        if dx * dx + dy * dy < robot_limit * robot_limit:
            sx, sy, found = sx + dx, sy + dy, True
    for dx, dy in wall_pushes(obs.x, obs.y, wall_limit, arena):
        sx, sy, found = sx + dx, sy + dy, True
    return (sx, sy) if found else None


def wall_pushes(x: float, y: float, limit: float, arena: ArenaGeometry) -> list[tuple[float, float]]:
    """(own position - nearest point of the wall's centre line) for each wall whose face is within ``limit``."""
    half = OBSTACLE_THICKNESS / 2.0
    out = []
    for gap, push in ((x, (x + half, 0.0)), (arena.width - x, (-(arena.width - x) - half, 0.0)),
                      (y, (0.0, y + half)), (arena.height - y, (0.0, -(arena.height - y) - half))):
        if gap <= limit:
            out.append(push)
    for x0, y0, x1, y1 in arena.obstacles:
        px, py = nearest_on_segment(x, y, x0, y0, x1, y1)
        dx, dy = x - px, y - py
        if math.hypot(dx, dy) - half <= limit:
            out.append((dx, dy))
    return out


def nearest_on_segment(x: float, y: float, x0: float, y0: float, x1: float, y1: float) -> tuple[float, float]:
    """The point of segment (x0, y0)-(x1, y1) nearest (x, y)."""
    ex, ey = x1 - x0, y1 - y0
    length2 = ex * ex + ey * ey
    t = 0.0 if length2 == 0.0 else max(0.0, min(1.0, ((x - x0) * ex + (y - y0) * ey) / length2))
    return x0 + t * ex, y0 + t * ey
