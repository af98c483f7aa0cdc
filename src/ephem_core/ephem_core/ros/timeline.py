"""Where a lockstep step's time goes across processes: timestamped marks, off unless asked for.

With ``EPHEM_TIMELINE=DIR`` in its environment every ephem process keeps a
``(mark, CLOCK_MONOTONIC ns)`` pair at a handful of points of the batch
transport's step (the world taking an agents process's commands and
publishing the next observations; an agents process taking them, stepping
its robots and sending their commands; each knowledge publish and delivery),
samples its own CPU time every :data:`CPU_PERIOD` seconds, and writes both to
``DIR/<pid>.json`` when it exits. CLOCK_MONOTONIC is one clock for every
process of a machine, so the marks of the world, the agents processes and
the recorder line up: ``bench/step_timeline.py`` reads them and prints the
step's critical path and each process's CPU per step.

Hand-written because the tool made for the job, ros2_tracing (LTTng), is not
on PyPI and its tracepoints stop at rcl: they do not see where the Python
side of a callback spends its time. Off (the default), :func:`mark` is a
function that does nothing and no thread is started.
"""

from __future__ import annotations

import atexit
import json
import os
import sys
import threading
import time
from pathlib import Path

__all__ = ["CPU_PERIOD", "ENV", "enabled", "mark"]

ENV = "EPHEM_TIMELINE"
CPU_PERIOD = 0.1  # s between two samples of the process's CPU time

_marks: list[tuple[str, int]] = []
_cpu: list[tuple[int, int]] = []  # (CLOCK_MONOTONIC ns, the process's CPU ns)


def _record(name: str) -> None:
    _marks.append((name, time.monotonic_ns()))


def _off(name: str) -> None:
    """Timeline off: nothing is kept."""


def _sample_cpu() -> None:
    while True:
        _cpu.append((time.monotonic_ns(), time.process_time_ns()))
        time.sleep(CPU_PERIOD)


def _dump(folder: str) -> None:
    _cpu.append((time.monotonic_ns(), time.process_time_ns()))
    Path(folder).mkdir(parents=True, exist_ok=True)
    process = Path(sys.argv[0]).stem if sys.argv and sys.argv[0] else "python"
    (Path(folder) / f"{os.getpid()}.json").write_text(json.dumps({"process": process, "marks": _marks,
                                                                   "cpu": _cpu}))


def enabled() -> bool:
    return mark is _record


_folder = os.environ.get(ENV, "")
mark = _record if _folder else _off
if _folder:
    atexit.register(_dump, _folder)
    threading.Thread(target=_sample_cpu, name="ephem-timeline-cpu", daemon=True).start()
