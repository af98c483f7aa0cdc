"""The legend of a drawn run, one text for the web view and the movie so that both say the same.

The web page gets it in its metadata (``meta["legend"]``, see
:func:`ephem_analysis.view_model.trial_meta`); the movie draws it under the
arena (:func:`ephem_analysis.movie.render_movie`).
"""

from __future__ import annotations

from typing import Any

__all__ = ["LEGEND", "ROBOT_MARKS", "TARGET_NAMES"]

ROBOT_MARKS = (
    "thick black rim: innate knowledge",
    "white dot: a subtree learned by asking",
    "white ring: learned by eavesdropping (eu, passive)",
    "white square: grafted from the buffer (ebu)",
    "dashed grey ring: overheard subtrees in the buffer",
    "coloured ring: open query for that colour",
    "square in front: carried target",
)
TARGET_NAMES = ("red", "green", "yellow", "blue")

LEGEND: dict[str, Any] = {
    "robots": "robots by colours known",  # swatches of palette.KNOWLEDGE_RGB, 0..4
    "marks": list(ROBOT_MARKS),
    "targets": "targets and zones",  # swatches of palette.TARGET_RGB
    "target_names": list(TARGET_NAMES),
}
