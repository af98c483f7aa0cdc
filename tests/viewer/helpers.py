"""Helpers of the viewer tests: entry points as processes, reading their output with a deadline."""

from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FIVE = str(ROOT / "tests" / "data" / "five_robots.yaml")


def module(name: str, *args: str) -> list[str]:
    return [sys.executable, "-m", name, *args]


def wait_for_line(process: subprocess.Popen, needle: str, timeout: float, stream: str = "stdout") -> list[str]:
    """Read ``process``'s ``stream`` until a line contains ``needle``; the lines read.

    The deadline is checked between lines, so the process must print or end.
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


def view_url(process: subprocess.Popen, timeout: float = 30.0) -> str:
    """The address `view` prints when it serves."""
    lines = wait_for_line(process, "view: http://", timeout)
    return re.search(r"http://127\.0\.0\.1:\d+/", lines[-1]).group(0)
