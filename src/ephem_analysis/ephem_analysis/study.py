"""The study's condition names (Sarma et al. 2022, config/study.yaml) and the order reports list them in."""

from __future__ import annotations

import re
from typing import Any

__all__ = ["DURATION_CONDITIONS", "SIZE_CONDITIONS", "STUDY_ORDER", "condition_sort_key", "natural_key"]

DURATION_CONDITIONS = ("T1K", "T2K", "T5K", "T10K", "T20K")
SIZE_CONDITIONS = ("M1", "M2", "M3", "M4")
STUDY_ORDER = (*DURATION_CONDITIONS, *SIZE_CONDITIONS, "BL", "NL")


def natural_key(name: str) -> tuple[Any, ...]:
    """Numbers in a name compared as numbers: T1K, T2K, T10K (the parts alternate text, number, text)."""
    return tuple(int(part) if i % 2 else part for i, part in enumerate(re.split(r"(\d+)", name)))


def condition_sort_key(name: str) -> tuple[int, tuple[Any, ...]]:
    """The study's conditions in study order, then any other condition by name, numbers as numbers."""
    return (STUDY_ORDER.index(name), ()) if name in STUDY_ORDER else (len(STUDY_ORDER), natural_key(name))
