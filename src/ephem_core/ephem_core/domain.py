"""The swarm's vocabulary, each fact stated once: robot kinds and the colours each knows from birth."""

from __future__ import annotations

from ephem_core.messages import COLOUR_LETTERS, colour_from_letter

KINDS = ("I", "M", "R", "G", "Y", "B")
__all__ = ["COLOUR_LETTERS", "KINDS", "innate_colours", "innate_mask"]


def innate_colours(kind: str) -> frozenset[int]:
    """The colours a robot of ``kind`` knows from birth."""
    if kind == "I":
        return frozenset()
    if kind == "M":
        return frozenset(range(4))
    if kind in KINDS:
        return frozenset({colour_from_letter(kind)})
    raise ValueError(f"unknown robot kind {kind!r}, expected one of {', '.join(KINDS)}")


def innate_mask(kind: str) -> int:
    """Bit mask of the colours a robot of ``kind`` knows from birth."""
    return sum(1 << c for c in innate_colours(kind))
