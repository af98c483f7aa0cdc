"""Who is on the ROS graph: the nodes behind a topic's endpoints (rclpy's graph API).

Node names are not authenticated (docs/robustness.md, threat model), but
they are what the graph offers: a start-up gate that waits for the node
named ``recorder`` is not satisfied by any other reader of the topics, and a
topic with a publisher of an unexpected name is a perturbed trial.
"""

from __future__ import annotations

import os

from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.timer import Timer
from std_msgs.msg import String

from ephem_core import topics
from ephem_core.integrity import parse_trial_end
from ephem_core.ros import qos

RECORDER = "recorder"  # the recorder's node name (ephem_analysis.record_node)
WORLD = "world"  # the world's node name (ephem_world.world_node)
UNKNOWN = "_NODE_NAME_UNKNOWN_"  # rmw's name for an endpoint whose node is not discovered yet
# A node parameter override: no ~/get_type_description service (2 endpoints per
# node, for tools meeting an unknown type; ephem's types ship with ephem).
NO_TYPE_DESCRIPTION_SERVICE = Parameter("start_type_description_service", value=False)


def subscriber_nodes(node: Node, topic: str) -> list[str]:
    """Names of the nodes subscribed to ``topic`` (one entry per subscription)."""
    return [info.node_name for info in node.get_subscriptions_info_by_topic(topic)]


def publisher_nodes(node: Node, topic: str) -> list[str]:
    """Names of the nodes publishing on ``topic`` (one entry per publisher)."""
    return [info.node_name for info in node.get_publishers_info_by_topic(topic)]


def names_known() -> bool:
    """Whether this process learns other nodes' names: not as a plain client of a Fast DDS discovery
    server (it is told the endpoints it matches, without their node names; a super client is told all)."""
    return not os.environ.get("ROS_DISCOVERY_SERVER") or os.environ.get("ROS_SUPER_CLIENT", "").upper() == "TRUE"


def subscribed(node: Node, topics: list[str], name: str, count: int = 1) -> bool:
    """Whether ``count`` nodes called ``name`` read every one of ``topics`` (one subscription each).

    Where node names are not known (:func:`names_known`), a subscriber of an
    unknown node counts: the gate is then by number only, as before.
    """
    accepted = {name} if names_known() else {name, UNKNOWN}
    return all(sum(1 for n in subscriber_nodes(node, topic) if n in accepted) >= count for topic in topics)


class SubscribedGate:
    """:func:`subscribed` for many nodes of one process (one participant, so one graph view).

    A topic seen read by ``count`` nodes called ``name`` is not looked up
    again: a start-up gate only waits for readers to appear, and each lookup
    builds an info object per endpoint of the topic (N robots asking about a
    topic of N readers was N^2 objects at every poll).
    """

    def __init__(self, name: str, count: int = 1):
        self.name = name
        self.count = count
        self.seen: set[str] = set()

    def subscribed(self, node: Node, topics: list[str]) -> bool:
        for topic in topics:
            if topic not in self.seen:
                if not subscribed(node, [topic], self.name, self.count):
                    return False
                self.seen.add(topic)
        return True


class TrialEndWatch:
    """Subscribes one node to the world's end-of-trial announcement (``topics.STATUS``).

    ``ended`` is set when the node named ``world`` (and no one else is
    publishing there) announced the end of a trial of ``iterations`` steps;
    a foreign announcement is counted in ``refused`` and ignored.
    """

    def __init__(self, node: Node, iterations: int):
        self.node = node
        self.iterations = iterations
        self.ended: dict[str, int] | None = None
        self.refused = 0
        self.received: String | None = None
        self.retry: Timer | None = None
        node.create_subscription(String, topics.STATUS, self.on_status, qos.LATCHED)

    def on_status(self, message: String) -> None:
        self.received = message
        self.decide()

    def decide(self) -> None:
        """Take or refuse the announcement once the graph knows who publishes it."""
        message = self.received
        if message is None or self.ended is not None:
            return
        end = parse_trial_end(message.data, self.iterations)
        publishers = publisher_nodes(self.node, topics.STATUS)
        if UNKNOWN in publishers and end is not None:
            # A latched message can reach a late reader before the writer's node name
            # does: look again shortly (a timer, since no callback follows).
            if self.retry is None:
                self.retry = self.node.create_timer(0.1, self.decide, clock=Clock(clock_type=ClockType.STEADY_TIME))
            return
        if self.retry is not None:
            self.node.destroy_timer(self.retry)
            self.retry = None
        self.received = None
        # (No publisher left is fine: the world may have exited before a lagging reader took this.)
        if end is None or any(name != WORLD for name in publishers):
            self.refused += 1
            self.node.get_logger().warning(f"ignored an end-of-trial message on {topics.STATUS} "
                                           f"(publishers: {sorted(set(publishers))}): {message.data[:80]!r}")
            return
        self.ended = end
