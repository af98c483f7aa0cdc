"""Helpers of the ROS integration tests: run entry points as processes, read their bags."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
THREE = str(ROOT / "tests" / "data" / "three_robots.yaml")
DEMO = str(ROOT / "config" / "demo.yaml")


def module(name: str, *args: str) -> list[str]:
    return [sys.executable, "-m", name, *args]


def finish(process: subprocess.Popen, name: str, timeout: float) -> str:
    """Wait for ``process``; its output, or an assertion with everything it printed."""
    try:
        out, err = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        out, err = process.communicate()
        raise AssertionError(f"{name} did not finish within {timeout} s\nstdout:\n{out}\nstderr:\n{err}") from None
    assert process.returncode == 0, f"{name} exited {process.returncode}\nstdout:\n{out}\nstderr:\n{err}"
    return (out or "") + (err or "")


def wait_for_line(process: subprocess.Popen, needle: str, timeout: float, stream: str = "stdout") -> list[str]:
    """Read ``process``'s ``stream`` until a line contains ``needle``; the lines read.

    The timeout is checked between lines: the process must print regularly
    or end (a readline blocks until it does).
    """
    lines: list[str] = []
    source = getattr(process, stream)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = source.readline()
        if not line:
            if process.poll() is not None:
                break
            continue
        lines.append(line)
        if needle in line:
            return lines
    rest = ""
    if process.poll() is not None:
        rest = f"\n(exited {process.returncode}) stderr:\n{process.stderr.read() if process.stderr else ''}"
    raise AssertionError(f"no line with {needle!r} within {timeout} s; read:\n{''.join(lines)}{rest}")
