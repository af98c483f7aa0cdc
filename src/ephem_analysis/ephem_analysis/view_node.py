"""The viewer's ROS node: listens to a running trial and turns its world states into frames.

It never changes when or how a trial runs. The world and the agents start step 0 once they count
enough readers on their topics (docs/lockstep.md), so a reader that is not part of the trial must not
be counted before then. The node therefore reads at once only the latched ``/robot_<i>/knowledge/latest``
topics (which no readiness check counts; they give every robot's latest KnowledgeState when the viewer
joins a run midway) and, best effort, ``/world/commands`` (read by the world only, and counted by
nobody: the batch transport's hellos say which robots are ready, its command batches that the trial is
stepping), and subscribes to ``/clock``, ``/world/state``, ``/robot_<i>/knowledge`` and
``/knowledge/query`` only once the trial is under way: every robot is ready (per-robot transport: it
reads its observation topic, which an agent does only once ready; batch transport: its agents process
has said hello for it, or commands flow) and, if a recorder is in the graph, the recorder reads
``/clock``, ``/world/state`` and ``/world/events``; and that has held for 0.2 s. A viewer started first
therefore misses the first few steps of a trial, never the other way round.
"""

from __future__ import annotations

import os
import time
from collections import deque
from typing import Any

from rclpy.clock import Clock as RclpyClock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ephem_core.batch import READY
from ephem_core.ros import convert
from ephem_core.ros import qos
from ephem_core.ros.graph import TrialEndWatch
from ephem_core import topics
from ephem_interfaces import msg as ros

from ephem_analysis.view_model import ViewModel
from ephem_analysis.view_server import FrameStore

SPEED_WINDOW = 2.0  # s of /clock arrivals the speed is measured over
STALE_AFTER = 2.0  # s without /clock: the run is not moving
SETTLE = 0.2  # s the graph must look started before the viewer subscribes (a recorder may lag)

# /clock comes every step: best effort, so a slow viewer never holds the world back.
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
# /world/commands, only to learn that the trial started: best effort too (hellos repeat).
COMMANDS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=64, reliability=ReliabilityPolicy.BEST_EFFORT)


class ViewNode(Node):
    def __init__(self, robot_names: list[str], model: ViewModel, store: FrameStore, iterations: int = 1,
                 world_timeout: float | None = None):
        super().__init__(f"viewer_{os.getpid()}", start_parameter_services=False)
        # A viewer gives up on a world that never appears (a trial ended, or started on another domain);
        # one that has seen its trial stays, showing the last frames.
        self.end = TrialEndWatch(self, iterations, world_timeout)
        self.names = robot_names
        self.model = model
        self.store = store
        self.subscribed = False
        self.clock_step = -1
        self.last_clock = 0.0
        self.samples: deque[tuple[float, int]] = deque()
        self.speed = 0.0
        self.looked_started_at: float | None = None
        for name in robot_names:
            # Each robot's latest state (latched): the knowledge of a trial joined midway.
            self.create_subscription(ros.KnowledgeState, topics.knowledge_latest(name), self.on_knowledge,
                                     qos.LATCHED)
        self.announced: set[int] = set()  # robots whose agents process said hello (batch transport)
        self.stepping = False  # a command batch of a step was heard: the trial runs
        self.commands_sub = self.create_subscription(ros.CommandBatch, topics.COMMANDS, self.on_command_batch,
                                                     COMMANDS_QOS)
        steady = RclpyClock(clock_type=ClockType.STEADY_TIME)
        self.graph_timer = self.create_timer(0.05, self.on_graph_timer, clock=steady)

    def on_command_batch(self, message: ros.CommandBatch) -> None:
        if message.step == READY:
            self.announced.update(int(i) for i in message.robots)
        else:
            self.stepping = True

    def gave_up(self) -> bool:
        """No world appeared within the wait: nothing will ever come to show."""
        return self.end.failure is not None and not self.end.world_seen

    def robots_ready(self) -> bool:
        if self.stepping or self.announced >= set(range(len(self.names))):
            return True  # batch transport
        return all(self.count_subscribers(topics.observation(name)) >= 1 for name in self.names)

    def trial_started(self) -> bool:
        if not self.robots_ready():
            return False
        if ("recorder", self.get_namespace()) in self.get_node_names_and_namespaces():  # this swarm's recorder
            for topic in (topics.CLOCK, topics.STATE, topics.EVENTS):
                if not any(info.node_name == "recorder" for info in self.get_subscriptions_info_by_topic(topic)):
                    return False
        return True

    def on_graph_timer(self) -> None:
        now = time.monotonic()
        if not self.trial_started():
            self.looked_started_at = None
            return
        if self.looked_started_at is None:
            self.looked_started_at = now
        if now - self.looked_started_at < SETTLE:
            return
        self.destroy_timer(self.graph_timer)
        self.destroy_subscription(self.commands_sub)
        self.subscribe()

    def subscribe(self) -> None:
        depth = qos.reliable(max(256, 4 * len(self.names)))
        self.create_subscription(Clock, topics.CLOCK, self.on_clock, CLOCK_QOS)
        self.create_subscription(ros.WorldState, topics.STATE, self.on_state, qos.RECORDED)
        self.create_subscription(ros.KnowledgeQuery, topics.QUERY, self.on_query, depth)
        for name in self.names:
            self.create_subscription(ros.KnowledgeState, topics.knowledge(name), self.on_knowledge, depth)
        self.subscribed = True
        # rclpy's get_logger has no annotation; mypy.ini excludes rclpy's untyped calls, but names this one
        # after the subclass (ViewNode.get_logger), which the exclusion does not cover (also below)
        self.get_logger().info("trial under way: listening")  # type: ignore[no-untyped-call]

    def on_clock(self, message: Clock) -> None:
        dt_ns = max(1, int(round(self.store.meta["dt"] * 1e9)))
        step = (message.clock.sec * 1_000_000_000 + message.clock.nanosec) // dt_ns
        now = time.monotonic()
        if self.clock_step < 0:
            self.get_logger().info(f"first /clock: step {step}")  # type: ignore[no-untyped-call]
        if step < self.clock_step:  # a new trial on this domain: start the speed over
            self.samples.clear()
        self.clock_step = step
        self.last_clock = now
        self.samples.append((now, step))
        while len(self.samples) > 2 and now - self.samples[0][0] > SPEED_WINDOW:
            self.samples.popleft()
        t0, s0 = self.samples[0]
        self.speed = (step - s0) / (now - t0) if now > t0 else 0.0

    def on_state(self, message: ros.WorldState) -> None:
        self.store.add(self.model.frame(convert.world_state_from_ros(message)))

    def on_knowledge(self, message: ros.KnowledgeState) -> None:
        self.model.knowledge_state(convert.state_from_ros(message))

    def on_query(self, message: ros.KnowledgeQuery) -> None:
        self.model.query(convert.query_from_ros(message))

    def status(self) -> dict[str, Any]:
        """For ``/api/status`` (called from the HTTP threads; reads plain attributes only)."""
        now = time.monotonic()
        moving = self.clock_step >= 0 and now - self.last_clock < STALE_AFTER
        state = "running" if moving else ("stopped" if self.clock_step >= 0 else "waiting")
        return {"state": state, "subscribed": self.subscribed, "clock_step": self.clock_step,
                "speed": round(self.speed, 1) if moving else 0.0}
