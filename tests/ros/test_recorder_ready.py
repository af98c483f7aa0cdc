"""A recorder says it is ready (``recorder/ready``) only once its readers have matched every writer of the trial.

DDS matches the two ends of a topic each on its own: a robot's writer can
count the recorder while the recorder's reader has not matched it yet, and
what the robot publishes meanwhile is not recorded. A world with
``--wait-for-recorder`` starts on the recorder's signed announcement, which
comes from its readers' matched events, not on the node's name in the graph.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from types import SimpleNamespace

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from ephem_analysis import record_node
from ephem_analysis.bags import BagWriter
from ephem_core import topics, trial_key
from ephem_core.config import load_experiment
from ephem_core.config.fingerprint import fingerprint
from ephem_core.ros import auth, graph, qos
from ephem_interfaces import msg as ros

from .swarm_helpers import ROOT

KEY = trial_key.new_key()


def spin_until(executor: SingleThreadedExecutor, condition: Callable[[], bool], seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and not condition():
        executor.spin_once(timeout_sec=0.05)
    return condition()


def robot_writers(node: Node, name: str, state: bool = True) -> None:
    node.create_publisher(ros.KnowledgeQuery, topics.QUERY, qos.KNOWLEDGE)
    node.create_publisher(ros.KnowledgeResponse, topics.RESPONSE, qos.KNOWLEDGE)
    if state:
        node.create_publisher(ros.KnowledgeState, topics.STATES, qos.KNOWLEDGE)


def test_the_recorder_is_ready_once_every_writer_is_matched_and_only_then(ros_domain, tmp_path):
    spec = load_experiment(str(ROOT / "config" / "demo.yaml")).spec("demo", 0)
    config = spec.to_dict()
    names = ["robot_0", "robot_1", "robot_2"]
    rclpy.init()
    executor = SingleThreadedExecutor()
    recorder = record_node.RecordNode(BagWriter(tmp_path / "bag", config), names, 0.02, 10, key=KEY, config=config)
    world = Node("world")
    config_writer = auth.SignedPublisher(world.create_publisher(ros.TrialConfig, topics.CONFIG, qos.LATCHED), KEY)
    config_writer.publish(ros.TrialConfig(fingerprint=fingerprint(config), config=json.dumps(config, default=str)))
    world.create_publisher(Clock, topics.CLOCK, qos.RECORDED)
    world.create_publisher(ros.WorldEvent, topics.EVENTS, qos.RECORDED)
    world.create_publisher(ros.WorldState, topics.STATE, qos.RECORDED)
    robots = [Node(name) for name in names]
    for robot, name in zip(robots, names, strict=True):
        robot_writers(robot, name, state=name != "robot_2")  # robot_2's state writer comes later
    ready = graph.RecordersReady(world, fingerprint(config), KEY)
    other = graph.RecordersReady(world, "another configuration", KEY)
    nodes = [recorder, world, *robots]
    for node in nodes:
        executor.add_node(node)
    try:
        # Everything else matches within this wait; the recorder lacks one reader's match, and says nothing.
        held = fingerprint(config)
        assert spin_until(executor, lambda: recorder.short == {topics.STATES}
                          and recorder.end.world_config == held, 20), (recorder.short, recorder.end.world_config)
        spin_until(executor, lambda: False, 1.0)
        assert not recorder.said_ready
        assert recorder.not_ready() == "writers on 1 topic(s): knowledge/states 2/3"  # what it logs while waiting
        assert ready.ready == set()
        robots[2].create_publisher(ros.KnowledgeState, topics.STATES, qos.KNOWLEDGE)
        assert spin_until(executor, lambda: len(ready.ready) == 1, 20), recorder.short
        (said,) = ready.ready
        assert said.endswith(" /recorder")
        assert other.ready == set()  # a recorder of another configuration does not count
    finally:
        for node in nodes:
            node.destroy_node()
        recorder.writer.close()
        rclpy.shutdown()


def test_an_announcement_counts_once_per_recorder_and_only_for_this_configuration():
    refused: list[str] = []
    watch = SimpleNamespace(fingerprint="abc", ready=set(), refuse=refused.append)

    def hear(data: str) -> None:
        graph.RecordersReady.on_ready(watch, SimpleNamespace(data=data))  # type: ignore[arg-type]

    hear(graph.ready_text("abc", "/recorder"))
    hear(graph.ready_text("abc", "/recorder"))  # the same recorder again (a second match of its writer)
    hear(json.dumps({"ready": "host 2 /recorder", "fingerprint": "abc"}))
    hear(json.dumps({"ready": "host 3 /recorder", "fingerprint": "xyz"}))
    hear("not json")
    hear(json.dumps({"fingerprint": "abc"}))
    assert len(watch.ready) == 2
    assert refused == ["a recorder of another configuration", "not a recorder's announcement",
                       "not a recorder's announcement"]
