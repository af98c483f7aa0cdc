"""Who is on the ROS graph: the nodes behind a topic's endpoints (rclpy's graph API), the world's
end and configuration as each process hears them, and the recorders' ready announcements.

Node names are not authenticated (docs/robustness.md, threat model), but
they are what the graph offers: a topic with a publisher of an unexpected
name is a perturbed trial. What a process starts on is signed instead: the
world's configuration, and each recorder's ready (``RecordersReady``).
"""

from __future__ import annotations

import json
import os
import socket
import time
from collections.abc import Callable, Mapping
from typing import Any

from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.timer import Timer

from ephem_core import topics
from ephem_core.config import fingerprint as config_fingerprint
from ephem_core.domain_ids import domain_id_from_env
from ephem_core.integrity import parse_trial_end
from ephem_core.ros import auth, qos
from ephem_interfaces import msg as ros

RECORDER = "recorder"  # the recorder's node name (ephem_analysis.record_node)
WORLD = "world"  # the world's node name (ephem_world.world_node)
UNKNOWN = "_NODE_NAME_UNKNOWN_"  # rmw's name for an endpoint whose node is not discovered yet
# Seconds a world may be gone from the graph, without its end heard, before a process says so: the
# world waits for its readers' acknowledgement of the end before it leaves (ACK_WAIT), so a reader
# that saw it leave without the end will not hear it; the grace only covers the order in which the
# unmatch and the last sample are handed to the callbacks.
WORLD_GONE_GRACE = 3.0
WORLD_CHECK_PERIOD = 0.25  # s between two looks at the world's deadline (steady clock)
# A node parameter override: no ~/get_type_description service (2 endpoints per
# node, for tools meeting an unknown type; ephem's types ship with ephem).
NO_TYPE_DESCRIPTION_SERVICE = Parameter("start_type_description_service", value=False)


def publisher_nodes(node: Node, topic: str) -> list[str]:
    """Names of the nodes publishing on ``topic`` (one entry per publisher)."""
    return [info.node_name for info in node.get_publishers_info_by_topic(topic)]


def ready_text(fingerprint: str, node: str) -> str:
    """A recorder's ready announcement (``topics.RECORDER_READY``): the world configuration it holds, and
    which recorder it is (host, process and node: several recorders of one name each count once)."""
    return json.dumps({"ready": f"{socket.gethostname()} {os.getpid()} {node}", "fingerprint": fingerprint},
                      sort_keys=True)


class RecordersReady:
    """Counts the recorders ready to record a trial of ``fingerprint`` (their announcements, signed
    with ``key`` like every ephem message): what a world with ``--wait-for-recorder`` starts on."""

    def __init__(self, node: Node, fingerprint: str, key: bytes | None):
        self.node = node
        self.fingerprint = fingerprint
        self.ready: set[str] = set()
        auth.checked_subscription(node, ros.TrialStatus, topics.RECORDER_READY, self.on_ready, qos.READY, key,
                                  self.refuse)

    def on_ready(self, message: Any) -> None:  # ros.TrialStatus, its code checked
        try:
            data = json.loads(message.data)
        except (ValueError, RecursionError):
            data = None
        if not isinstance(data, dict) or not isinstance(data.get("ready"), str):
            self.refuse("not a recorder's announcement")
        elif data.get("fingerprint") != self.fingerprint:
            self.refuse("a recorder of another configuration")
        else:
            self.ready.add(data["ready"])

    def refuse(self, reason: str) -> None:
        self.node.get_logger().warning(f"ignored a message on {topics.RECORDER_READY}: {reason}")


def where(node: Node) -> str:
    """The node's domain (and namespace, if not the root): what a start-up failure names."""
    namespace = node.get_namespace()
    return f"domain {domain_id_from_env()}" + (f" (namespace {namespace})" if namespace != "/" else "")


class TrialEndWatch:
    """Subscribes one node to the world's end-of-trial announcement (``topics.STATUS``).

    ``ended`` is set when the world announced the end of a trial of
    ``iterations`` steps: with the trial's ``key``, an announcement whose code
    is the trial's; without one, an announcement of the node named ``world``
    while no one else publishes there. A foreign announcement is counted in
    ``refused`` and ignored.

    With ``world_timeout`` (seconds) the watch also bounds the wait for the
    world, by the matches of its status writer (DDS's own graph events):
    ``failure`` says why this process should give up, once no world
    appeared within ``world_timeout``, or the world left without the end.
    """

    def __init__(self, node: Node, iterations: int, world_timeout: float | None = None, key: bytes | None = None,
                 config: Mapping[str, Any] | None = None):
        self.node = node
        self.iterations = iterations
        self.key = key
        self.ended: dict[str, int] | None = None
        self.refused = 0
        self.received: Any = None  # the TrialStatus not decided yet
        self.retry: Timer | None = None
        self.failure: str | None = None
        self.world_timeout = world_timeout
        self.world_seen = False
        self.world_publishers = 0
        self.changed = time.monotonic()  # when the world's writers last came or went (or the watch began)
        # Signed like every ephem message: with the trial's key only a process of the trial can end it.
        self.subscription = auth.checked_subscription(
            node, ros.TrialStatus, topics.STATUS, self.on_status, qos.LATCHED, key, self.refuse,
            event_callbacks=SubscriptionEventCallbacks(matched=self.on_matched))
        # With this process's ``config`` (TrialSpec.to_dict()): the world's must be the same (one trial, one config).
        self.config = config
        self.world_config: str | None = None  # the fingerprint of the world's configuration, once heard
        self.config_differs: str | None = None  # the keys that differ, when this process refused to start on them
        self.on_config_heard: Callable[[], None] = lambda: None  # once world_config is set (the recorder's ready)
        if config is not None:
            auth.checked_subscription(node, ros.TrialConfig, topics.CONFIG, self.on_config, qos.LATCHED, key,
                                      self.refuse_config)
        self.deadline_timer: Timer | None = None
        if world_timeout is not None:
            self.deadline_timer = node.create_timer(WORLD_CHECK_PERIOD, self.check_world,
                                                    clock=Clock(clock_type=ClockType.STEADY_TIME))

    def on_matched(self, status: Any) -> None:  # rmw_matched_status_t (rclpy's pybind type, untyped)
        if status.current_count > 0 and not self.world_seen:
            self.node.get_logger().info(f"found the world on {where(self.node)}")
        self.world_publishers = status.current_count
        self.world_seen = self.world_seen or status.current_count > 0
        self.changed = time.monotonic()

    def check_world(self) -> None:
        """Give up on a world that never came, or that left without announcing the end."""
        if self.ended is not None or self.failure is not None:
            if self.deadline_timer is not None:
                self.node.destroy_timer(self.deadline_timer)
                self.deadline_timer = None
            return
        if self.world_publishers > 0 or self.world_timeout is None:
            return
        waited = time.monotonic() - self.changed
        if not self.world_seen and waited > self.world_timeout:
            self.failure = f"no world on {where(self.node)} after {self.world_timeout:g} s{auth.key_mismatch()}"
        elif self.world_seen and waited > WORLD_GONE_GRACE:
            self.failure = (f"the world on {where(self.node)} left without announcing the end of the trial"
                            f"{auth.key_mismatch()}")

    def on_status(self, message: Any) -> None:  # ros.TrialStatus, its code checked
        self.received = message
        self.decide()

    def on_config(self, message: Any) -> None:  # ros.TrialConfig, its code checked
        """Compare the world's effective configuration with this process's: a difference is a failure."""
        if self.config is None:
            return
        try:
            theirs = json.loads(message.config)
        except ValueError:
            theirs = None
        if not isinstance(theirs, dict) or config_fingerprint.fingerprint(theirs) != message.fingerprint:
            self.refuse_config("transport: a configuration that does not match its fingerprint")
            return
        self.world_config = message.fingerprint
        differ = config_fingerprint.differences(theirs, self.config)
        # After the end it is too late to refuse: the bag keeps the world's fingerprint, and its verdict says.
        if differ and self.failure is None and self.ended is None:
            self.config_differs = differ
            self.failure = f"the world on {where(self.node)} runs another configuration than this process: {differ}"
        self.on_config_heard()

    def refuse_config(self, reason: str) -> None:
        self.node.get_logger().warning(f"ignored a message on {topics.CONFIG}: {reason}")

    def refuse(self, reason: str) -> None:
        """A status message that is not the trial's (its code, its size): counted, never taken."""
        self.refused += 1
        self.node.get_logger().warning(f"ignored a message on {topics.STATUS}: {reason}")

    def decide(self) -> None:
        """Take or refuse the announcement once the graph knows who publishes it."""
        message = self.received
        if message is None or self.ended is not None:
            return
        end = parse_trial_end(message.data, self.iterations)
        if self.key is not None and end is not None:
            self.received = None  # its code is the trial's: whoever else publishes here cannot end it
            self.ended = end
            return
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
