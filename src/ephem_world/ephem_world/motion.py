"""Where robots and targets may be: placement, the unicycle step's arithmetic, solid obstacle walls.

Pure numpy on the world's arrays (``ephem_world.world.World._move``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

__all__ = ["_clip", "push_out_of_walls", "sample_outside", "wrap_angle"]

_TWO_PI = 2.0 * math.pi


def _clip(values: npt.NDArray[np.float64], low: float, high: float) -> npt.NDArray[np.float64]:
    """``np.clip(values, low, high)`` for finite values, as its documentation defines it (2-3x cheaper at N = 50).

    The one difference: a -0.0 clipped at a bound of 0.0 becomes 0.0 (np.clip
    keeps -0.0). The motion cannot tell: a zero speed moves a robot by a zero
    of either sign, which leaves its (positive) coordinate as it was.
    """
    return np.minimum(np.maximum(values, low), high)


def wrap_angle(theta: np.ndarray) -> np.ndarray:
    """Wrap angles to ``[-pi, pi)``."""
    out = np.mod(theta + math.pi, _TWO_PI) - math.pi
    # np.mod can round up to exactly 2 pi for tiny negative inputs.
    return np.where(out >= math.pi, out - _TWO_PI, out)


def push_out_of_walls(x: np.ndarray, y: np.ndarray, walls: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions with every robot closer than ``reach`` to a wall's centre line put back at ``reach``.

    ``walls`` is (k, 4): the centre lines (x0, y0, x1, y1). A robot is pushed
    along the line from the nearest point of the centre line (walls are
    capsule-shaped at the ends), one wall after the other in wall order. The
    reference's walls are physical boxes the robots collide with
    (KTBT-MECHANISMS.md section 6, "Obstacles").
    """
    for x0, y0, x1, y1 in walls.tolist():
        ex, ey = x1 - x0, y1 - y0
        t = np.clip(((x - x0) * ex + (y - y0) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        px, py = x0 + t * ex, y0 + t * ey
        dx, dy = x - px, y - py
        d = np.hypot(dx, dy)
        inside = d < reach
        if not inside.any():
            continue
        on_line = d[inside] == 0.0  # exactly on the centre line: out along +y
        scale = reach / np.where(on_line, 1.0, d[inside])
        x = x.copy()
        y = y.copy()
        x[inside] = px[inside] + np.where(on_line, 0.0, dx[inside] * scale)
        y[inside] = py[inside] + np.where(on_line, reach, dy[inside] * scale)
    return x, y


def sample_outside(rng: np.random.Generator, k: int, bounds: tuple[float, float, float, float],
                   allowed: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``k`` points uniform in ``bounds`` where ``allowed``, by batched rejection sampling.

    Each round draws the missing count of x-coordinates, then as many
    y-coordinates, and keeps in draw order those allowed (the world's
    placement, ``ephem_world.world``'s docstring).
    """
    x0, y0, x1, y1 = bounds
    xs: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    missing = k
    while missing > 0:
        bx = rng.uniform(x0, x1, missing)
        by = rng.uniform(y0, y1, missing)
        ok = allowed(bx, by)
        xs.append(bx[ok])
        ys.append(by[ok])
        missing -= int(ok.sum())
    if not xs:
        return np.zeros(0), np.zeros(0)
    return np.concatenate(xs), np.concatenate(ys)
