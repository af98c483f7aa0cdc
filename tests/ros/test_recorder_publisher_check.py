"""The recorder's look each second starts from the graph's nodes, not from every topic of the trial.

A topic's publishers are looked up by scanning the whole graph, and a trial
of N robots has 3 N + 8 topics: at N = 1000 a look at every topic each
second took a core. Each second the recorder now lists the nodes and looks
only at the trial topics of a node that is not the trial's own, or of two
nodes that share a name; every topic is looked at once more at the end.
"""

from __future__ import annotations

import time

import rclpy
from rclpy.node import Node

from ephem_analysis import record_node
from ephem_analysis.bags import BagWriter
from ephem_core import topics
from ephem_core.config import load_experiment
from ephem_core.ros import qos
from ephem_interfaces import msg as ros

from .swarm_helpers import ROOT


def checked_until(node, looked: list[str], want: set[str], timeout: float = 20.0) -> set[str]:
    """Run the look each second until it reports ``want`` (discovery takes a moment), or time out."""
    deadline = time.monotonic() + timeout
    seen: set[str] = set()
    while time.monotonic() < deadline:
        looked.clear()
        node.check_some_publishers()
        seen = set(looked)
        if seen >= want:
            break
        time.sleep(0.1)
    return seen


def test_the_look_each_second_touches_only_the_topics_of_foreign_nodes(ros_domain, tmp_path, monkeypatch):
    spec = load_experiment(str(ROOT / "config" / "demo.yaml")).spec("demo", 0)
    names = [f"robot_{i}" for i in range(200)]
    looked: list[str] = []
    real = record_node.graph.publisher_nodes
    monkeypatch.setattr(record_node.graph, "publisher_nodes", lambda node, topic: looked.append(topic) or real(node, topic))
    rclpy.init()
    node = record_node.RecordNode(BagWriter(tmp_path / "bag", spec.to_dict()), names, 0.02, 10)
    # The trial's own: a robot and the world, each publishing where it may.
    robot = Node("robot_5")
    robot.create_publisher(ros.KnowledgeState, topics.knowledge("robot_5"), qos.RECORDED)
    world = Node("world")
    world.create_publisher(ros.WorldEvent, topics.EVENTS, qos.RECORDED)
    # Foreign: a node of no trial name on a robot's topic, and a second node named robot_7.
    intruder = Node("intruder")
    intruder.create_publisher(ros.KnowledgeState, topics.knowledge("robot_9"), qos.RECORDED)
    intruder.create_publisher(ros.KnowledgeQuery, topics.QUERY, qos.KNOWLEDGE)
    twins = [Node("robot_7"), Node("robot_7")]
    twins[0].create_publisher(ros.KnowledgeState, topics.knowledge("robot_7"), qos.RECORDED)
    twins[1].create_publisher(ros.KnowledgeState, topics.knowledge("robot_7"), qos.RECORDED)
    others = [robot, world, intruder, *twins]
    try:
        foreign = {topics.knowledge("robot_9"), topics.QUERY, topics.knowledge("robot_7")}
        seen = checked_until(node, looked, foreign)
        assert seen == foreign, seen  # nothing of robot_5's or the world's, none of the other 605
        reasons = set(node.audit.foreign)
        assert "a publisher of an unexpected node on /robot_*/knowledge" in reasons, reasons
        assert "a publisher of an unexpected node on /knowledge/query" in reasons, reasons
        assert "a second publisher named on /robot_*/knowledge" in reasons, reasons
        looked.clear()
        node.check_publishers()  # the end of the trial: every topic
        assert sorted(looked) == sorted(node.expected)
        assert len(looked) == 3 * len(names) + 9  # knowledge, command and observation per robot, 9 of the trial
    finally:
        for other in others:
            other.destroy_node()
        node.destroy_node()
        node.writer.close()
        rclpy.shutdown()
