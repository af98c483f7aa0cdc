"""The recorder reads every robot's states on one topic and writes each under its robot's own.

One reader of ``/knowledge/states`` (not one per robot: 1000 of them stalled
the recorder's streams, docs/performance.md); the bag still has
``/robot_<i>/knowledge``, as the in-process engine writes it, and a state of
no robot of the trial is refused, not written under a topic it names.
"""

from __future__ import annotations

import rclpy

from ephem_analysis import record_node
from ephem_analysis.bags import BagWriter, iter_messages
from ephem_core import topics
from ephem_core.config import load_experiment
from ephem_core.ros import convert
from ephem_interfaces import msg as ros

from .swarm_helpers import ROOT


def state(robot: str, step: int) -> ros.KnowledgeState:
    return ros.KnowledgeState(step=step, seq=0, robot=robot, kind="I", learned_at=[-1] * 4, event="spawn",
                              event_colour=255)


def test_each_state_goes_under_its_robots_topic_and_one_of_no_robot_is_refused(ros_domain, tmp_path):
    spec = load_experiment(str(ROOT / "config" / "demo.yaml")).spec("demo", 0)
    rclpy.init()
    recorder = record_node.RecordNode(BagWriter(tmp_path / "bag", spec.to_dict()), ["robot_0", "robot_1"], 0.02, 10)
    try:
        assert recorder.count_subscribers(topics.knowledge("robot_1")) == 0  # no reader per robot
        assert recorder.count_subscribers(topics.STATES) == 1
        take = recorder._make(topics.STATES, convert.state_from_ros)
        take(state("robot_1", 3))
        take(state("robot_9", 4))
        take(state("robot_0/knowledge/../../robot_1", 5))
    finally:
        recorder.writer.close()
        recorder.destroy_node()
        rclpy.shutdown()
    assert recorder.audit.foreign == {"/knowledge/states: knowledge state of no robot of this trial": 2}
    written = [(topic, m.robot, m.step) for topic, _, m in iter_messages(tmp_path / "bag")]
    assert written == [("/robot_1/knowledge", "robot_1", 3)]
