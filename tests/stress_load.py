"""The stress tier's load: one busy process per core, for the length of a test run and no longer.

``make test-stress`` runs the DDS tests (``tests/ros``, ``tests/robustness``) with ``--stress-load``:
the run then keeps every core busy with processes of its own, at the tests' own priority, so a test
whose verdict depends on the machine's speed or load fails there before it fails in CI.

The load stops itself: each process leaves when the run ends (``stop``), when the pytest process
that started it is gone (it checks its parent), or after ``MAX_SECONDS`` whatever happens.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

MAX_SECONDS = 90 * 60  # the longest a load process lives: CI's own bound on a run
CHECK_EVERY = 0.2  # s of spinning between two looks at the parent and the deadline

_LOOP = f"""
import os, sys, time
parent, deadline = int(sys.argv[1]), time.monotonic() + float(sys.argv[2])
while os.getppid() == parent and time.monotonic() < deadline:
    until = time.monotonic() + {CHECK_EVERY}
    while time.monotonic() < until:
        sum(range(1000))
"""


def start(cores: int | None = None, seconds: float = MAX_SECONDS) -> list[subprocess.Popen]:
    """Start one busy process per core (``os.cpu_count()`` by default)."""
    count = cores or os.cpu_count() or 1
    return [subprocess.Popen([sys.executable, "-c", _LOOP, str(os.getpid()), str(seconds)],
                             stdin=subprocess.DEVNULL) for _ in range(count)]


def stop(load: list[subprocess.Popen]) -> None:
    for process in load:
        process.terminate()
    for process in load:
        try:
            process.wait(5)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def busy(load: list[subprocess.Popen]) -> bool:
    """Whether every load process is still running."""
    return bool(load) and all(process.poll() is None for process in load)


if __name__ == "__main__":  # a load by hand, e.g. beside a benchmark: python tests/stress_load.py 60
    processes = start(seconds=float(sys.argv[1]) if len(sys.argv) > 1 else MAX_SECONDS)
    try:
        while busy(processes):
            time.sleep(1)
    finally:
        stop(processes)
