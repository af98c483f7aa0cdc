"""spin() seals what must not be lost before it takes the nodes down (ephem_core.ros.spin)."""

from __future__ import annotations

import subprocess
import sys

import pytest

SCRIPT = r"""
import rclpy
from ephem_core.ros import spin
spin.init("probe", [])
node = rclpy.create_node("teardown_probe")
seen = []
def before(signum):
    seen.append((signum, node.get_name(), rclpy.ok(), len(node.get_node_names()) >= 1))
spin.spin([node], done=lambda: True, before_teardown=before, teardown_max=30.0)
print("before", seen, "after", rclpy.ok(), flush=True)
"""


@pytest.mark.timeout(60)
def test_before_teardown_runs_while_the_node_is_alive(ros_domain):
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=50)
    assert done.returncode == 0, done.stderr
    assert "before [(0, 'teardown_probe', True, True)] after False" in done.stdout, done.stdout + done.stderr
