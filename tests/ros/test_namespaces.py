"""Two swarms on one ROS domain in two namespaces (issue 16): each one gets its own inproc result.

The two trials have different seeds, so a robot that heard the other swarm's
knowledge messages, a world that counted the other's robots, or a recorder
that took the other's messages (or clock) would break lockstep identity with
``inproc``. Lockstep makes the result independent of the machine's speed.
"""

from __future__ import annotations

import pytest

from ephem_analysis.bags import iter_messages, read_bag
from ephem_bringup.engine import run_trial
from ephem_core.config import load_experiment

from .swarm_helpers import ROOT, finish, module

FIVE = str(ROOT / "tests" / "data" / "five_robots.yaml")
ITERATIONS = 600


@pytest.mark.timeout(300)
def test_two_namespaced_swarms_on_one_domain_each_equal_inproc(ros_domain, processes, tmp_path):
    swarms = {}
    # One swarm per transport: per-robot also runs the robot nodes on sim time (/clock).
    for trial, (namespace, transport) in enumerate((("/swarm_a", "batch"), ("/swarm_b", "per-robot"))):
        out = tmp_path / namespace.strip("/")
        swarms[namespace] = (trial, out, processes(module(
            "ephem_bringup.swarm", "--config", FIVE, "--condition", "view", "--trial", str(trial),
            "--iterations", str(ITERATIONS), "--out", str(out), "--namespace", namespace,
            "--transport", transport)))
    rows = {}
    for namespace, (trial, out, process) in swarms.items():
        finish(process, f"swarm in {namespace}", timeout=280)
        spec = load_experiment(FIVE).spec("view", trial, ITERATIONS)
        bag = out / spec.name
        rows[namespace] = read_bag(bag).rows
        assert rows[namespace] == run_trial(spec), namespace
        # The bag keeps the canonical names, whatever namespace the swarm ran in.
        recorded = {topic for topic, _, _ in iter_messages(bag)}
        assert {"/clock", "/world/state", "/knowledge/query", "/robot_0/knowledge"} <= recorded, recorded
        assert not any(topic.startswith("/swarm_") for topic in recorded), recorded
    assert rows["/swarm_a"] != rows["/swarm_b"]  # two different trials: crosstalk could not hide
    assert rows["/swarm_a"][-1]["queries_sent"] > 0  # knowledge messages were on the wire


def test_swarm_refuses_a_bad_namespace(processes, tmp_path):
    process = processes(module("ephem_bringup.swarm", "--config", FIVE, "--condition", "view",
                               "--out", str(tmp_path / "out"), "--namespace", "swarm a"))
    out, err = process.communicate(timeout=60)
    assert process.returncode == 2, (out, err)
    assert err.startswith("swarm: --namespace 'swarm a'"), err
    assert "Traceback" not in err, err
    assert not (tmp_path / "out").exists()


RESOLVE = """\
import sys
from rclpy.node import Node
from ephem_core import topics
from ephem_core.ros import spin
spin.init("resolve", sys.argv[1:])
node = Node("probe")
for name in ("/clock", topics.CLOCK, topics.QUERY, topics.knowledge("robot_3")):
    print(node.resolve_topic_name(name))
"""


@pytest.mark.parametrize(("ros_args", "expected"), [
    ([], ["/clock", "/clock", "/knowledge/query", "/robot_3/knowledge"]),
    (["--ros-args", "-r", "__ns:=/swarm_a"],
     ["/swarm_a/clock", "/swarm_a/clock", "/swarm_a/knowledge/query", "/swarm_a/robot_3/knowledge"]),
    # A /clock rule of one's own wins over the one that follows the namespace.
    (["--ros-args", "-r", "__ns:=/swarm_a", "-r", "/clock:=/shared_clock"],
     ["/shared_clock", "/swarm_a/clock", "/swarm_a/knowledge/query", "/swarm_a/robot_3/knowledge"]),
])
def test_topics_and_sim_time_clock_follow_the_namespace(ros_domain, processes, ros_args, expected):
    """What rclpy's use_sim_time subscribes to (the absolute /clock) is the namespace's clock the world publishes."""
    import sys

    out = finish(processes([sys.executable, "-c", RESOLVE, *ros_args]), "resolve", timeout=60)
    assert [line for line in out.split() if line.startswith("/")] == expected


def test_recorded_names_are_the_root_namespace_names():
    from ephem_core import topics
    from ephem_core.errors import ConfigError

    assert topics.recorded(topics.QUERY) == "/knowledge/query"
    assert topics.recorded(topics.knowledge("robot_1")) == "/robot_1/knowledge"
    assert topics.recorded("/clock") == "/clock"
    assert all(not name.startswith("/") for name in (topics.QUERY, topics.RESPONSE, topics.EVENTS, topics.STATE,
                                                   topics.CLOCK, topics.OBSERVATIONS, topics.COMMANDS))
    assert topics.check_namespace("/swarm_a/x1") == "/swarm_a/x1"
    for bad in ("swarm_a", "/", "/swarm_a/", "//a", "/1a", "/a b"):
        with pytest.raises(ConfigError):
            topics.check_namespace(bad)
