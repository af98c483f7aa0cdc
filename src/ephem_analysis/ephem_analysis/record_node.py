"""The recorder: an rclpy node that writes every recorded topic of a trial to a rosbag2 bag.

It subscribes with the same reliable QoS and depth the publishers use, so in
lockstep no message is lost, converts each message to the core dataclass
and hands it to the same :class:`~ephem_analysis.bags.BagWriter` the
``inproc`` engine uses: both backends produce the same bag.

What cannot be the trial's is not written but counted, by reason, in the
audit (:class:`~ephem_core.integrity.TrialAudit`) that goes into the bag's
metadata: a ``/clock`` step outside ``0 .. N-1`` or repeated, a knowledge
state, query or response of no robot of the trial. Knowledge states come on
one topic, ``/knowledge/states``, and go into the bag under their robot's
``/robot_<i>/knowledge``. Once a second it also looks at the nodes of the graph, and at
the topics published by any node that is not the trial's own (or whose name
two nodes share), and at the end of the trial at who publishes on every
topic of the trial: a publisher whose node is not the expected one (the world for
``/clock``, ``/world/*`` and the observations, robot i for
``/robot_i/knowledge`` and its command, a robot for ``/knowledge/*``), or a
second one of the same name, marks the trial perturbed (node names are what
the graph offers without DDS security: docs/robustness.md).

With the trial key (``ephem_core.trial_key``) every recorded message except
``/clock`` is taken as raw bytes and checked before it is deserialised: a
knowledge message larger than a genuine one can be, or one whose
authentication code is not the trial's, is not written but counted
(``<topic>: transport: bad or missing authentication code``), which marks
the trial perturbed. Without a key the bag says ``unauthenticated``.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Callable, Mapping
from typing import Any

from rclpy.clock import Clock as WallClock
from rclpy.clock_type import ClockType
from rclpy.event_handler import QoSSubscriptionMatchedInfo, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription
from rosgraph_msgs.msg import Clock

from ephem_core.integrity import TrialAudit
from ephem_core.messages import KnowledgeState, sender_of
from ephem_core.ros import auth, convert, graph
from ephem_core.ros import qos
from ephem_core import topics
from ephem_interfaces import msg as ros

from ephem_analysis.bags import BagError, BagWriter

CLOCK = topics.recorded(topics.CLOCK)
# Why the look each second starts from the nodes, not the topics: a topic's publishers are looked up
# by scanning the whole graph (0.8-1.8 ms per topic at N = 1000, about 3000 topics). Every topic each
# second took 47 s of the recorder's CPU in a 15-step trial of 1000 robots; 64 topics a second, round
# robin, still took 29 s of a 30-step trial (cProfile of record_main, 16 320 look-ups).
# An agents process's host node (ephem_agent.host_node.host_name): its robots' runs, or first, last and a digest.
HOST_NAME = re.compile(r"agents_[0-9]+_[0-9]+(?:(?:__[0-9]+_[0-9]+)*|_[0-9a-f]{8})")
WAITING_REPORT_PERIOD = 30.0  # s: as often as an agents process's host says what it waits for


def knowledge_reader_bounds(namespace: str, robots: int) -> dict[str, int]:
    """The most samples the recorder's knowledge readers (queries, responses, states) hold untaken: the
    hosts' depth (qos.knowledge_readers), 16 per robot.

    Its readers keep every sample (qos.KNOWLEDGE: a flood must cost time, never a genuine message), so
    without a bound a flood of 1 MB strings it has not taken yet sits in its memory
    (``bench/flood_bench.py --recorder --unbounded``: +1104 MB against the agents' +165 MB). With one, a
    full reader refuses the next sample and the robots' reliable writers, which keep every sample too,
    send it again (``fastdds_profile``). Keyed by the resolved topic name, the profile's key
    (``spin.init`` writes it before the participant exists).
    """
    depth = qos.knowledge_readers(robots).depth
    prefix = namespace.rstrip("/")
    return {f"{prefix}/{topic}": depth for topic in (topics.QUERY, topics.RESPONSE, topics.STATES)}


class RecordNode(Node):
    def __init__(self, writer: BagWriter, robot_names: list[str], dt: float, iterations: int,
                 state_period: int = 100, key: bytes | None = None, world_timeout: float | None = None,
                 config: dict[str, Any] | None = None, bounded: Mapping[str, int] | None = None):
        # The trial's length is needed: the audit checks every one of its steps (an unbounded one never ends).
        if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
            raise ValueError(f"RecordNode: iterations must be a positive int, got {iterations!r}")
        super().__init__(graph.RECORDER)
        self.writer = writer
        self.dt_ns = int(round(dt * 1e9))
        self.names = list(robot_names)
        self.robots = set(robot_names)
        self.iterations = iterations
        self.audit = TrialAudit(self.iterations, robot_names, state_period)
        self.audit.authentication = "authenticated" if key is not None else "unauthenticated"
        self.key = key
        query_limit, response_limit = auth.knowledge_size_limits(robot_names)
        self.messages = 0
        # Every message taken off the wire, written or refused: what the drain at the end watches, so a
        # recorder behind a flood of refused forgeries does not stop with genuine messages still queued.
        self.handled = 0
        self.failed: BagError | None = None  # the write error that stopped the recording
        self.last_step = -1
        self.first_step = 2**62  # the first /clock step this recorder took
        # With this recorder's config: a world with another one is refused before step 0 (one trial, one config).
        self.end = graph.TrialEndWatch(self, self.iterations, world_timeout, key, config)
        # Robots whose state writer this recorder matched: from the graph, at its first step and at each
        # match after it (the states reader's matched status counts writers but names none).
        self.writers_matched: set[str] = set()
        # Ready (topics.RECORDER_READY) once each recorded topic's reader has matched its writers: DDS's
        # matched events, counted here. A topic in ``short`` still lacks some.
        self.writers_needed: dict[str, int] = {}
        self.writers_now: dict[str, int] = {}  # topic -> writers its reader has matched (DDS's count)
        self.matches_changed = 0  # matched events so far
        self.short: set[str] = set()
        self.pub_ready = auth.SignedPublisher(self.create_publisher(ros.TrialStatus, topics.RECORDER_READY, qos.READY),
                                              key)
        self.said_ready = False
        self.end.on_config_heard = self.say_ready
        # Until ready, every WAITING_REPORT_PERIOD s: what it still waits for (a start-up that does not connect).
        self.waiting_timer = self.create_timer(WAITING_REPORT_PERIOD, self.on_waiting_timer,
                                               clock=WallClock(clock_type=ClockType.STEADY_TIME))
        self.subscribe(query_limit, response_limit, bounded)
        self.watch_publishers()
        self.checked_at_end = False
        # (handled, matches_changed) when holds_everything last found something owed (None: not since)
        self.settled_at: tuple[int, int] | None = None

    def subscribe(self, query_limit: int, response_limit: int, bounded: Mapping[str, int] | None) -> None:
        """Every recorded topic, each reader counting its writers for the ready (``writers_of``)."""
        n = len(self.names)
        self.create_subscription(Clock, topics.CLOCK, self.on_clock, qos.RECORDED,
                                 event_callbacks=SubscriptionEventCallbacks(matched=self.writers_of(topics.CLOCK, 1)))
        knowledge = [self.record(ros.KnowledgeQuery, topics.QUERY, convert.query_from_ros, qos.KNOWLEDGE, query_limit,
                                 matched=self.writers_of(topics.QUERY, n)),
                     self.record(ros.KnowledgeResponse, topics.RESPONSE, convert.response_from_ros, qos.KNOWLEDGE,
                                 response_limit, matched=self.writers_of(topics.RESPONSE, n))]
        knowledge.append(self.record(ros.KnowledgeState, topics.STATES, convert.state_from_ros, qos.KNOWLEDGE,
                                     matched=self.matched_state_writers(self.writers_of(topics.STATES, n))))
        self.check_bounded(knowledge, bounded)
        self.record(ros.WorldEvent, topics.EVENTS, convert.event_from_ros, qos.RECORDED,
                    matched=self.writers_of(topics.EVENTS, 1))
        self.record(ros.WorldState, topics.STATE, convert.world_state_from_ros, qos.RECORDED,
                    matched=self.writers_of(topics.STATE, 1))

    def watch_publishers(self) -> None:
        """Who may publish on each topic of the trial, recorded or not (the lockstep's own), looked at
        once a second (``check_some_publishers``) and at the end (``check_publishers``)."""
        world = {graph.WORLD}
        self.expected = {topics.CLOCK: world, topics.EVENTS: world, topics.STATE: world, topics.STATUS: world,
                         topics.OBSERVATIONS: world, topics.QUERY: self.robots, topics.RESPONSE: self.robots,
                         topics.STATES: self.robots, topics.COMMANDS: set()}  # the agents processes' hosts: HOST_NAME
        for name in self.names:
            self.expected[topics.knowledge(name)] = {name}
            self.expected[topics.observation(name)] = world
            self.expected[topics.command(name)] = {name}
        self.foreign_publishers: set[tuple[str, str]] = set()
        self.own_nodes = {*self.robots, graph.WORLD}  # publish on trial topics (hosts too: HOST_NAME)
        self.by_resolved = {self.resolve_topic_name(topic): topic for topic in self.expected}
        self.create_timer(1.0, self.check_some_publishers, clock=WallClock(clock_type=ClockType.STEADY_TIME))

    def finished(self) -> bool:
        """Whether to stop (a write failed, or the world announced the end); at the end, one last look
        at the publishers: a trial shorter than the check's period would otherwise never be looked at."""
        if self.failed is not None or self.end.failure is not None:
            return True
        if self.end.ended is None:
            return False
        if not self.checked_at_end:
            self.checked_at_end = True
            self.audit.take_end(self.end.ended)  # with each robot's final state, which the drain waits for
            self.check_publishers()
        return True

    def holds_everything(self) -> bool:
        """After the end: the last step's /clock and each robot's final state (the world's count) recorded.

        The drain goes on until then (DRAIN_MAX at most): a quiet wire is not proof of
        an empty one while a reliable writer is repairing a lost sample. What a writer that has
        left the graph still owes will never come: it is not waited for.
        """
        if self.end.ended is None:
            return True  # stopped by a signal: nothing more is due
        steps = min(self.iterations, int(self.end.ended.get("finished", self.iterations)))
        # A reliable writer delivers in order: with its last step in, every step that can still
        # come has come (a late recorder's first steps never will; they make the bag incomplete).
        # A world that has left owes nothing more (it waited for this recorder's acknowledgements).
        if self.last_step < steps - 1 and self.end.world_publishers > 0:
            return False
        if self.end.config is not None and self.end.world_config is None and self.end.world_publishers > 0:
            return False  # the world's configuration, latched, is still owed: the bag keeps its fingerprint
        # Each robot's final state, while state writers are still matched (an agents process waits for
        # this recorder's acknowledgements before it leaves, so what it owes comes first): not a
        # robot declared missing (dead), and not a state published before this recorder's first
        # step or its match of the robot's writer (a late recorder never gets it).
        looked = (self.handled, self.matches_changed)
        if self.settled_at == looked:
            return False  # nothing came or left since the last look, which found something owed
        self.settled_at = looked
        dead = {self.names[i] for i in self.audit.missing if 0 <= i < len(self.names)}
        if self.writers_now.get(topics.STATES, 0) > 0 and any(
                name not in dead and step >= self.first_step and not self.audit.before_match(name, step)
                and not self.audit.holds_final(name) for name, (_, step) in self.audit.finals.items()):
            return False
        # Every knowledge message the world counted, while the knowledge topics still have writers: not of
        # a robot this recorder matched late, nor any when it took its first step late.
        writers = self.writers_now.get(topics.QUERY, 0) + self.writers_now.get(topics.RESPONSE, 0)
        owed = [name for name in self.audit.knowledge_owed() if name not in self.audit.matched_late]
        if writers and owed and self.first_step == 0:
            return False
        self.settled_at = None
        return True

    def check_bounded(self, readers: list[Subscription], bounded: Mapping[str, int] | None) -> None:
        """Warn when a knowledge reader's resolved name has no bound (a remap the profile did not foresee:
        the recording is the same, its memory unbounded under a flood)."""
        unbounded = [sub.topic_name for sub in readers if bounded is not None and sub.topic_name not in bounded]
        if unbounded:
            Node.get_logger(self).warning(f"no memory bound for the readers of {', '.join(unbounded)} (bounded: "
                                          f"{', '.join(sorted(bounded or {}))}): a flood can fill this recorder's "
                                          "memory")

    def record(self, msg_type: Any, topic: str, from_ros: Callable[[Any], Any], profile: QoSProfile,
               max_size: int | None = None,
               matched: Callable[[QoSSubscriptionMatchedInfo], None] | None = None) -> Subscription:
        """Subscribe to ``topic`` as raw bytes, checked (size, then the trial's code) before deserialising.

        ``matched``: called with DDS's matched status when a writer comes or goes.
        """
        shown = topics.recorded(topic)

        def refuse(reason: str) -> None:
            self.handled += 1
            self.audit.refuse_foreign(f"{shown}: {reason}")

        events = SubscriptionEventCallbacks(matched=matched) if matched is not None else None
        return auth.checked_subscription(self, msg_type, topic, self._make(topic, from_ros), profile, self.key,
                                         refuse, max_size, event_callbacks=events)

    def writers_of(self, topic: str, needed: int) -> Callable[[QoSSubscriptionMatchedInfo], None]:
        """The matched callback of ``topic``'s reader, which is short until ``needed`` writers have matched."""
        self.writers_needed[topic] = needed
        self.short.add(topic)

        def on_matched(status: QoSSubscriptionMatchedInfo) -> None:
            self.writers_now[topic] = status.current_count
            self.matches_changed += 1
            if status.current_count >= needed:
                self.short.discard(topic)
            else:
                self.short.add(topic)
            self.say_ready()

        return on_matched

    def say_ready(self) -> None:
        """Once, when every reader has matched its writers and the world's configuration is this one's."""
        if self.said_ready or self.short or self.end.world_config is None or self.end.failure is not None:
            return
        self.said_ready = True
        self.destroy_timer(self.waiting_timer)
        self.pub_ready.publish(ros.TrialStatus(data=graph.ready_text(self.end.world_config,
                                                                     self.get_fully_qualified_name())))
        self.get_logger().info("matched every writer of the trial: ready")  # type: ignore[no-untyped-call]

    def not_ready(self) -> str:
        """What this recorder still lacks before it says it is ready, in a few words."""
        lacking = [f"{topic} {self.writers_now.get(topic, 0)}/{self.writers_needed[topic]}"
                   for topic in sorted(self.short)]
        out = [f"writers on {len(lacking)} topic(s): {', '.join(lacking[:3])}{', ...' if len(lacking) > 3 else ''}"
               ] if lacking else []
        if self.end.world_config is None:
            out.append("the world's configuration")
        return "; ".join(out)

    def on_waiting_timer(self) -> None:
        if not self.said_ready and self.end.failure is None:
            self.get_logger().warning(  # type: ignore[no-untyped-call]
                f"not ready to record yet, waiting for: {self.not_ready()}")

    def state_writers(self) -> set[str]:
        """The robots of this trial that publish knowledge states, as the graph has them now."""
        return set(graph.publisher_nodes(self, topics.STATES)) & self.robots

    def matched_state_writers(self, count: Callable[[QoSSubscriptionMatchedInfo], None]
                              ) -> Callable[[QoSSubscriptionMatchedInfo], None]:
        """Matches of state writers once the trial is under way: a robot's first is a late match (the
        audit names the states published before it, ``TrialAudit.matched_late``); any other, a writer
        lost (its participant's lease ran out, or it died) or matched again, is logged: what it publishes
        unmatched is lost to this reader, and the audit names the gap. ``count``: the ready count's
        callback of the same reader."""
        def on_matched(status: QoSSubscriptionMatchedInfo) -> None:
            count(status)
            change = status.current_count_change
            if self.last_step < 0 or self.end.ended is not None or not change:
                return
            now = self.state_writers()
            if change > 0:
                for name in sorted(now - self.writers_matched):
                    self.audit.matched_late[name] = self.last_step
                self.writers_matched |= now
            what = f"lost the match of {-change}" if change < 0 else f"matched {change}"
            gone = sorted(self.writers_matched - now)
            self.get_logger().warning(  # type: ignore[no-untyped-call]
                f"{what} knowledge state writer(s) at step {self.last_step}"
                + (f"; not in the graph: {', '.join(gone[:5])}{', ...' if len(gone) > 5 else ''}" if gone else ""))

        return on_matched

    def _make(self, topic: str, from_ros: Callable[[Any], Any]) -> Callable[[Any], None]:
        topic = topics.recorded(topic)  # the bag's name, the same in any namespace

        def callback(message: Any) -> None:
            self.handled += 1
            data = from_ros(message)
            reason = self.foreign(topic, data)
            if reason:
                self.audit.refuse_foreign(reason)
                return
            self.audit.message(topic, data)
            # A robot's states go under its own topic: the bag has /robot_<i>/knowledge, as inproc writes it.
            shown = topics.recorded(topics.knowledge(data.robot)) if isinstance(data, KnowledgeState) else topic
            self.write(shown, data.step, data)

        return callback

    def activity(self) -> int:
        """Messages handled so far, written or refused: the drain at the end goes on while either grows
        (refused forgeries still queued behind the last written message are counted in the audit)."""
        return self.handled

    def foreign(self, topic: str, data: Any) -> str:
        """Why a message cannot be this trial's ("" if it can)."""
        if topic in (topics.recorded(topics.QUERY), topics.recorded(topics.RESPONSE)):
            if sender_of(data) not in self.robots:
                return f"{topic}: sender is not a robot of this trial"
        elif isinstance(data, KnowledgeState) and data.robot not in self.robots:
            return f"{topic}: knowledge state of no robot of this trial"
        if not 0 <= data.step < self.iterations:
            return f"{topic}: step outside the trial"
        return ""

    def on_clock(self, message: Clock) -> None:
        self.handled += 1
        step = (message.clock.sec * 1_000_000_000 + message.clock.nanosec) // self.dt_ns
        if not 0 <= step < self.iterations or step in self.audit.clock_steps:
            self.audit.refuse_foreign("/clock: step outside the trial or repeated")
            return
        self.audit.clock(step)
        if self.last_step < 0:  # the trial is under way for this recorder: who it matched until now
            self.writers_matched = self.state_writers()
        self.last_step = max(self.last_step, step)
        self.first_step = min(self.first_step, step)
        self.write(CLOCK, step, step)

    def check_some_publishers(self) -> None:
        """The trial topics that a node not the trial's own publishes on, each looked at (once a second)."""
        for topic in sorted(self.suspect_topics()):
            self.check_topic(topic)

    def suspect_topics(self) -> set[str]:
        """Trial topics published by a node that is not the trial's, or by one of two nodes of one name."""
        nodes = Counter(self.get_node_names_and_namespaces())
        out: set[str] = set()
        for (name, namespace), count in nodes.items():
            if count == 1 and (name in self.own_nodes or HOST_NAME.fullmatch(name)):
                continue
            try:
                published = self.get_publisher_names_and_types_by_node(name, namespace)
            except RuntimeError:  # rclpy's NodeNameNonExistentError is one: it left the graph meanwhile
                continue
            out.update(self.by_resolved[topic] for topic, _ in published if topic in self.by_resolved)
        return out

    def check_publishers(self) -> None:
        """Count every publisher on a trial topic whose node is not the one expected there.

        Each expected node has one publisher per topic: a second one of the
        same name is an impostor too (node names are not authenticated).
        """
        for topic in self.expected:
            self.check_topic(topic)

    def check_topic(self, topic: str) -> None:
        allowed = self.expected[topic]
        names = graph.publisher_nodes(self, topic)
        for name in set(names):
            if name == graph.UNKNOWN:
                continue  # its node's name is not discovered yet: looked at again at its next turn
            expected = name in allowed or (topic == topics.COMMANDS and HOST_NAME.fullmatch(name))
            if expected and names.count(name) == 1:
                continue
            if (topic, name) not in self.foreign_publishers:
                self.foreign_publishers.add((topic, name))
                what = "a second publisher named" if expected else "a publisher of an unexpected node"
                shown = "/" + re.sub(r"(^|/)robot_[0-9]+/", r"\1robot_*/", topic.lstrip("/"))
                self.audit.refuse_foreign(f"{what} on {shown}")
                # rclpy's get_logger has no annotation; mypy.ini excludes rclpy's untyped calls, but names
                # this one after the subclass (RecordNode.get_logger), which the exclusion does not cover
                self.get_logger().warning(  # type: ignore[no-untyped-call]
                    f"node {name[:40]!r} publishes on {topic}: the trial is perturbed")

    def write(self, topic: str, step: int, data: Any) -> None:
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
