"""Where a lockstep step's time goes across processes: timestamped marks, off unless asked for.

With ``EPHEM_TIMELINE=DIR`` in its environment every ephem process keeps a
``(mark, CLOCK_MONOTONIC ns)`` pair at a handful of points of the batch
transport's step (the world taking an agents process's commands and
publishing the next observations; an agents process taking them, stepping
its robots and sending their commands; each knowledge publish and delivery)
and writes them to ``DIR/<pid>.json`` when it exits. CLOCK_MONOTONIC is one
clock for every process of a machine, so the marks of the world and of the
agents processes line up: ``bench/step_timeline.py`` reads them and prints
the step's critical path.

Hand-written because the tool made for the job, ros2_tracing (LTTng), is not
on PyPI and its tracepoints stop at rcl: they do not see where the Python
side of a callback spends its time. Off (the default), :func:`mark` is a
function that does nothing.
"""

from __future__ import annotations

import atexit
import json
import os
import time
from pathlib import Path

__all__ = ["ENV", "enabled", "mark"]

ENV = "EPHEM_TIMELINE"

_marks: list[tuple[str, int]] = []


def _record(name: str) -> None:
    _marks.append((name, time.monotonic_ns()))


def _off(name: str) -> None:
    """Timeline off: nothing is kept."""


def _dump(folder: str) -> None:
    if _marks:
        Path(folder).mkdir(parents=True, exist_ok=True)
        (Path(folder) / f"{os.getpid()}.json").write_text(json.dumps(_marks))


def enabled() -> bool:
    return mark is _record


_folder = os.environ.get(ENV, "")
mark = _record if _folder else _off
if _folder:
    atexit.register(_dump, _folder)
