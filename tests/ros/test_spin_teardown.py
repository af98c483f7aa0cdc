"""spin() seals what must not be lost before it takes the nodes down (ephem_core.ros.spin)."""

from __future__ import annotations

import signal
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


BEFORE_SPIN = r"""
import sys
import rclpy
from ephem_core.ros import spin
spin.init("probe", [])
node = rclpy.create_node("early_signal_probe")
print("made", flush=True)
sys.stdin.readline()  # the test signals this process here: its node is on the graph, it does not spin yet
print("spin gave", spin.spin([node]), flush=True)
"""


@pytest.mark.timeout(60)
def test_a_signal_before_spin_stops_the_process_like_one_while_spinning(ros_domain):
    probe = subprocess.Popen([sys.executable, "-c", BEFORE_SPIN], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    assert probe.stdout is not None
    assert probe.stdout.readline() == "made\n"
    probe.send_signal(signal.SIGTERM)
    out, err = probe.communicate("go\n", timeout=50)
    assert probe.returncode == 0, err
    assert "spin gave 15" in out, out + err


HUNG = r"""
import time
import rclpy
from ephem_core.ros import spin
spin.init("probe", [])
node = rclpy.create_node("hung_teardown_probe")
node.destroy_node = lambda: time.sleep(120)  # a teardown that never ends, as Fast DDS's once did
print("spinning", flush=True)
spin.spin([node], done=lambda: True, teardown_max=1.0)
print("not reached", flush=True)
"""


@pytest.mark.timeout(60)
def test_a_hung_teardown_is_ended_by_sigalrm_with_every_threads_stack(ros_domain):
    from ephem_core.cli import TEARDOWN_HUNG

    done = subprocess.run([sys.executable, "-c", HUNG], capture_output=True, text=True, timeout=50)
    assert done.returncode == TEARDOWN_HUNG == -signal.SIGALRM, done.stderr
    assert "spinning" in done.stdout
    assert "not reached" not in done.stdout
    assert "Timeout (0:00:01)!" in done.stderr  # faulthandler's dump, before the SIGALRM
    assert "in <lambda>" in done.stderr
