"""The stress tier's load (tests/stress_load.py): busy while it runs, and it always stops."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

import stress_load


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / 100  # utime + stime, in clock ticks of 10 ms


@pytest.mark.subprocess
def test_the_load_keeps_its_cores_busy_and_stops():
    load = stress_load.start(cores=2)
    try:
        assert stress_load.busy(load)
        deadline = time.monotonic() + 30
        while min(cpu_seconds(p.pid) for p in load) < 0.3:  # a condition, not a sleep: each has spun a while
            assert time.monotonic() < deadline
            assert stress_load.busy(load)
            time.sleep(0.05)
    finally:
        stress_load.stop(load)
    assert all(p.returncode is not None for p in load)


@pytest.mark.subprocess
def test_the_load_ends_by_itself_at_its_deadline():
    load = stress_load.start(cores=1, seconds=0.5)
    assert load[0].wait(30) == 0


@pytest.mark.subprocess
def test_the_load_leaves_when_its_parent_is_gone(tmp_path):
    # A parent that starts a load for an hour, prints its pid and dies without stopping it.
    script = (f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); import stress_load; "
              "p = stress_load.start(cores=1, seconds=3600)[0]; print(p.pid, flush=True)")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=30, check=True)
    pid = int(done.stdout.split()[0])
    deadline = time.monotonic() + 30
    while Path(f"/proc/{pid}").exists() and Path(f"/proc/{pid}/stat").read_text().split(")")[1].split()[0] != "Z":
        assert time.monotonic() < deadline, "the orphaned load process is still running"
        time.sleep(0.05)
