"""The recorder: an rclpy node that writes every recorded topic of a trial to a rosbag2 bag.

It subscribes with the same reliable QoS and depth the publishers use, so in
lockstep no message is lost, converts each message to the core dataclass
and hands it to the same :class:`~ephem_analysis.bags.BagWriter` the
``inproc`` engine uses: both backends produce the same bag.
"""

from __future__ import annotations

from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from ephem_core.ros import convert
from ephem_core.ros import qos
from ephem_core import topics
from ephem_interfaces import msg as ros

from ephem_analysis.bags import BagError

CLOCK = topics.recorded(topics.CLOCK)


class RecordNode(Node):
    def __init__(self, writer, robot_names: list[str], dt: float):
        super().__init__("recorder")
        self.writer = writer
        self.dt_ns = int(round(dt * 1e9))
        self.messages = 0
        self.failed: BagError | None = None  # the write error that stopped the recording
        self.last_step = -1
        self.create_subscription(Clock, topics.CLOCK, self.on_clock, qos.RECORDED)
        self.create_subscription(ros.KnowledgeQuery, topics.QUERY, self._make(topics.QUERY, convert.query_from_ros),
                                 qos.KNOWLEDGE)
        self.create_subscription(ros.KnowledgeResponse, topics.RESPONSE,
                                 self._make(topics.RESPONSE, convert.response_from_ros), qos.KNOWLEDGE)
        self.create_subscription(ros.WorldEvent, topics.EVENTS, self._make(topics.EVENTS, convert.event_from_ros),
                                 qos.RECORDED)
        self.create_subscription(ros.WorldState, topics.STATE, self._make(topics.STATE, convert.world_state_from_ros),
                                 qos.RECORDED)
        for name in robot_names:
            topic = topics.knowledge(name)
            self.create_subscription(ros.KnowledgeState, topic, self._make(topic, convert.state_from_ros),
                                     qos.RECORDED)

    def _make(self, topic: str, from_ros):
        topic = topics.recorded(topic)  # the bag's name, the same in any namespace

        def callback(message) -> None:
            data = from_ros(message)
            self.write(topic, data.step, data)

        return callback

    def on_clock(self, message: Clock) -> None:
        step = (message.clock.sec * 1_000_000_000 + message.clock.nanosec) // self.dt_ns
        self.last_step = max(self.last_step, step)
        self.write(CLOCK, step, step)

    def write(self, topic: str, step: int, data) -> None:
        # A failed write (disk full, ...) stops the recorder: kept here, not
        # raised into rclpy (which would log it with a traceback), and
        # reported by `record` as one error line.
        if self.failed is not None:
            return
        try:
            self.writer.write(topic, step, data)
        except BagError as error:
            self.failed = error
            return
        self.messages += 1
