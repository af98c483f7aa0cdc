"""A robot node recreates an endpoint whose match was lost on one side, and connects again (match_watch.py).

DDS cannot be made to lose a match on purpose; this runs the repair itself:
robot_0 is made to need one reader and one writer more than exist, and
its watch is told the process's other robots got far more matches, with no
stall: its start-up checks recreate each knowledge endpoint (twice, the
most), and once it needs what exists the three robots must connect, each
topic with one writer and one reader per node.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from .swarm_helpers import THREE

SCRIPT = r"""
import sys, time
import rclpy
from ephem_agent.agent_node import AgentNode
from ephem_agent.match_watch import MatchWatch
from ephem_core import topics
from ephem_core.config import load_experiment
from ephem_core.seeding import robot_seeds

spec = load_experiment(sys.argv[1]).spec("in_range", 0)
rclpy.init()
eager = MatchWatch(stall=0.0)
eager.best.update({"query readers": 99, "response readers": 99, "query writers": 99, "response writers": 99})
seeds = robot_seeds(spec.seed, len(spec.kinds))
robots = [AgentNode(spec, i, seeds[i], send_command=lambda i, c: None, match_watch=eager if i == 0 else None)
          for i in range(len(spec.kinds))]
# robot_0 needs one reader and one writer more than there are: it cannot connect, and lags
robots[0].listeners += 1
robots[0].index_of = dict(robots[0].index_of, ghost=len(spec.kinds))
executor = rclpy.executors.SingleThreadedExecutor()
for robot in robots:
    executor.add_node(robot)
def spin_until(condition):
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not condition():
        executor.spin_once(timeout_sec=0.05)
kinds = ("query readers", "response readers", "query writers", "response writers")
spin_until(lambda: all(eager.recreated.get(("robot_0", kind), 0) == eager.retries for kind in kinds))
print("recreated", sum(eager.recreated.values()), flush=True)
robots[0].listeners -= 1
robots[0].index_of.pop("ghost")
spin_until(lambda: all(robot.ready for robot in robots))
print("ready", all(robot.ready for robot in robots), flush=True)
probe = robots[1]
print("endpoints", probe.count_publishers(topics.QUERY), probe.count_subscribers(topics.QUERY),
      probe.count_publishers(topics.RESPONSE), probe.count_subscribers(topics.RESPONSE), flush=True)
"""


@pytest.mark.timeout(120)
def test_recreated_endpoints_connect_again(ros_domain):
    done = subprocess.run([sys.executable, "-c", SCRIPT, THREE], capture_output=True, text=True, timeout=100)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert "ready True" in lines, done.stdout + done.stderr
    recreated = int(next(line for line in lines if line.startswith("recreated")).split()[1])
    assert recreated == 8, done.stdout  # each of the four knowledge endpoints, twice
    assert "a match lost on one side; the endpoint is recreated" in done.stderr
    assert "endpoints 3 3 3 3" in lines, done.stdout  # the old endpoints are gone
