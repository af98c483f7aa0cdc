"""Helpers of the viewer tests: entry points as processes, reading their output with a deadline."""

from __future__ import annotations

import re
import subprocess

from ros.swarm_helpers import ROOT, module, wait_for_line  # noqa: F401  (re-exported for the viewer tests)

FIVE = str(ROOT / "tests" / "data" / "five_robots.yaml")


def view_url(process: subprocess.Popen, timeout: float = 30.0) -> str:
    """The address `view` prints when it serves."""
    lines = wait_for_line(process, "view: http://", timeout)
    return re.search(r"http://127\.0\.0\.1:\d+/", lines[-1]).group(0)
