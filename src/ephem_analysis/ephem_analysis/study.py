"""The study's condition names (Sarma et al. 2022, config/study.yaml) and the order reports list them in."""

from __future__ import annotations

__all__ = ["DURATION_CONDITIONS", "SIZE_CONDITIONS", "STUDY_ORDER", "condition_sort_key"]

DURATION_CONDITIONS = ("T1K", "T2K", "T5K", "T10K", "T20K")
SIZE_CONDITIONS = ("M1", "M2", "M3", "M4")
STUDY_ORDER = (*DURATION_CONDITIONS, *SIZE_CONDITIONS, "BL", "NL")


def condition_sort_key(name: str) -> tuple[int, str]:
    """The study's conditions in study order, then any other condition by name."""
    return (STUDY_ORDER.index(name), "") if name in STUDY_ORDER else (len(STUDY_ORDER), name)
