"""The recorder looks up a bounded number of topics' publishers per second (record_node.PUBLISHERS_CHECKED).

Each lookup scans the whole graph; at N = 1000 a look at every topic each
second took a core. It goes round robin instead, and every topic is looked
at once more at the end of the trial.
"""

from __future__ import annotations

import rclpy

from ephem_analysis import record_node
from ephem_analysis.bags import BagWriter
from ephem_core.config import load_experiment

from .swarm_helpers import ROOT


def test_the_publisher_check_goes_round_robin_over_every_topic(ros_domain, tmp_path, monkeypatch):
    spec = load_experiment(str(ROOT / "config" / "demo.yaml")).spec("demo", 0)
    names = [f"robot_{i}" for i in range(200)]
    looked: list[str] = []
    monkeypatch.setattr(record_node.graph, "publisher_nodes", lambda node, topic: looked.append(topic) or [])
    rclpy.init()
    node = record_node.RecordNode(BagWriter(tmp_path / "bag", spec.to_dict()), names, 0.02, 10)
    try:
        every = set(node.expected)
        assert len(every) > 2 * record_node.PUBLISHERS_CHECKED  # 3 per robot and the trial's own
        rounds = -(-len(every) // record_node.PUBLISHERS_CHECKED)
        for _ in range(rounds):
            node.check_some_publishers()
        assert len(looked) == record_node.PUBLISHERS_CHECKED * rounds  # the budget each second, no more
        assert set(looked) == every  # each topic within ceil(topics / PUBLISHERS_CHECKED) seconds
        assert looked[:len(every)] == node.check_order  # in order, none twice before all were seen
        looked.clear()
        node.check_publishers()  # the end of the trial: all at once
        assert sorted(looked) == sorted(every)
    finally:
        node.destroy_node()
        node.writer.close()
        rclpy.shutdown()
