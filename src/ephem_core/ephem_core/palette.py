"""Colours and knowledge summaries shared by everything that draws a run.

The web view, the movie and the world's RViz markers use one palette, so a
robot has the same colour everywhere.
"""

from __future__ import annotations

from collections.abc import Sequence

from ephem_core.domain import innate_mask

__all__ = ["KNOWLEDGE_RGB", "TARGET_RGB", "hex_colour", "innate_mask", "knowledge_pct", "popcount"]

# RGB in 0..1. Target and zone colours, indexed by colour (R, G, Y, B).
TARGET_RGB: tuple[tuple[float, float, float], ...] = (
    (0.86, 0.15, 0.15),
    (0.17, 0.63, 0.17),
    (0.95, 0.77, 0.06),
    (0.12, 0.47, 0.85),
)
# Robots by number of colours known, 0..4: grey, then purples of rising depth
# (a scale that none of the four target colours is on).
KNOWLEDGE_RGB: tuple[tuple[float, float, float], ...] = (
    (0.74, 0.74, 0.74),
    (0.78, 0.66, 0.93),
    (0.60, 0.45, 0.85),
    (0.42, 0.24, 0.70),
    (0.24, 0.0, 0.45),
)


def hex_colour(rgb: Sequence[float]) -> str:
    """``#rrggbb`` of an RGB triple in 0..1 (the web page and the movie use the same palette)."""
    return "#" + "".join(f"{round(255 * v):02x}" for v in rgb)


def popcount(mask: int) -> int:
    return bin(mask & 0b1111).count("1")


def knowledge_pct(known_masks: Sequence[int]) -> float:
    """Knowledge% = (R_k + G_k + Y_k + B_k) / (4 N) * 100 (BRIEF section 1)."""
    return 100.0 * sum(popcount(m) for m in known_masks) / (4 * len(known_masks)) if known_masks else 0.0
