"""Robots publish, each agents process listens once: the knowledge topics' endpoints on the real graph."""

from __future__ import annotations

import time

import pytest

from ephem_core import topics
from ephem_core.ros import graph

from .swarm_helpers import DEMO, finish, module


@pytest.mark.timeout(180)
def test_ten_robots_in_two_processes_have_ten_writers_and_one_reader_per_process(ros_domain, processes, tmp_path):
    """Issue 24's acceptance: 10 publishers (one per robot, named after it) and at most 4 subscriptions
    (the 2 hosts and the recorder; no viewer here) on /knowledge/query and /knowledge/response."""
    import rclpy

    swarm = processes(module("ephem_bringup.swarm", "--config", DEMO, "--condition", "demo", "--out", str(tmp_path),
                             "--agent-processes", "2"))
    robots = {f"robot_{i}" for i in range(10)}
    context = rclpy.Context()
    rclpy.init(context=context)
    seen: dict[str, tuple[list[str], list[str]]] = {}
    most_readers = 0
    try:
        probe = rclpy.create_node("graph_probe", context=context)
        deadline = time.monotonic() + 150
        while time.monotonic() < deadline and swarm.poll() is None:
            for topic in (topics.QUERY, topics.RESPONSE):
                writers = [info.node_name for info in probe.get_publishers_info_by_topic(topic)]
                readers = [info.node_name for info in probe.get_subscriptions_info_by_topic(topic)]
                most_readers = max(most_readers, len(readers))
                named = graph.UNKNOWN not in writers + readers  # a node's name can come after its endpoint
                if len(writers) == 10 and len(readers) == 3 and named:
                    seen[topic] = (sorted(writers), sorted(readers))
            if len(seen) == 2:
                break
            time.sleep(0.05)
        probe.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    finish(swarm, "swarm", 150)
    assert sorted(seen) == sorted([topics.QUERY, topics.RESPONSE]), f"the full graph was never seen: {seen}"
    for writers, readers in seen.values():
        assert writers == sorted(robots)  # every robot its own publisher, and nobody else
        assert readers == ["agents_0_4", "agents_5_9", "recorder"]
    assert most_readers <= 4
