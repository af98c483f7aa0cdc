"""The host node of an agents process: its one ear on the knowledge topics, its lockstep barrier, and,
with the batch transport, its link to the world.

The robots are their own nodes (each with its own publishers, ephem_agent.agent_node);
the host subscribes once to ``/knowledge/query`` and ``/knowledge/response``
for all of them, with reliable readers deep enough for a step's burst (DDS
delivers every message once), and puts each message into the process's
:class:`~ephem_agent.barrier.Barrier`. With ``own_ear`` (agents_main: the
process's participant matches no writer of its own with its readers,
``fastdds_profile``), its own robots' messages come from the robots
themselves as they publish them (:meth:`AgentsHost.hear_own`), not back
from DDS. When a step's announced messages are
all in, every robot of that step is handed its observation and the messages
from senders within its range (:class:`~ephem_agent.hearing.RangeBus`, as in
the in-process engine); each brain's range rule decides what it hears
(docs/lockstep.md).

Batch transport: each step the host takes the one ``ObservationBatch`` on
``/world/observations`` and sends its robots' commands back as one
``CommandBatch`` on ``/world/commands``. Before step 0 it repeats a hello
(``READY``) naming its robots and how many readers each robot's knowledge
writers have matched, once its own readers have every robot's writers.
Per-robot transport: each robot reads its own observation and publishes its
own command; the host reads ``/clock`` for the robots' lockstep window.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence

from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMessage

from ephem_core import topics, validation
from ephem_core.batch import CommandBatch
from ephem_core.config.trial import TrialSpec
from ephem_core.integrity import BARRIER_TIMEOUT_REASON
from ephem_core.messages import Command, KnowledgeMessage, Observation, sender_of
from ephem_core.ros import auth, batch_convert, convert, graph, qos, timeline
from ephem_interfaces import msg as ros

from ephem_agent.agent_node import AgentNode
from ephem_agent.barrier import Barrier, Release
from ephem_agent.codec import MAX_LENGTH as MAX_SUBTREE_LENGTH
from ephem_agent.hearing import RangeBus

__all__ = ["AgentsHost", "host_name"]

HELLO_PERIOD = 0.1  # s between two start-up checks (and hellos)
BARRIER_CHECK_PERIOD = 0.05  # s
WAITING_REPORT_PERIOD = 30.0  # s
REPLAYED_BATCH = "transport: observation batch of a step already taken (a replay)"
NAME_MAX = 200  # characters of a host name spelt out (ROS node names stay well under 255)


def host_name(indices: Sequence[int]) -> str:
    """The host node's name: its robots' runs, 'agents_0_4' for 0-4 and 'agents_0_0__5_5' for 0,5."""
    runs: list[list[int]] = []
    for i in sorted(indices):
        if runs and i == runs[-1][1] + 1:
            runs[-1][1] = i
        else:
            runs.append([i, i])
    name = "agents_" + "__".join(f"{a}_{b}" for a, b in runs)
    if len(name) > NAME_MAX:  # many runs: the first and last robot, and a digest of the rest
        name = f"agents_{runs[0][0]}_{runs[-1][1]}_{zlib.crc32(name.encode()):08x}"
    return name


class AgentsHost(Node):
    def __init__(self, spec: TrialSpec, indices: list[int], barrier_timeout: float, batch: bool = True,
                 key: bytes | None = None, recorders: int = 0, own_ear: bool = False):
        super().__init__(host_name(indices), start_parameter_services=False,
                         parameter_overrides=[graph.NO_TYPE_DESCRIPTION_SERVICE])
        self.indices = list(indices)
        self.names = list(spec.robot_names)
        self.n_robots = len(self.names)
        self.trial_robots = frozenset(self.names)
        # Node.get_logger is unannotated, and mypy takes a call through ``self`` for this class's own.
        self.logger: RcutilsLogger = Node.get_logger(self)
        self.robots: list[AgentNode] = []  # in the order of indices; set by attach()
        self.by_index: dict[int, AgentNode] = {}
        self.barrier = Barrier(self.names, barrier_timeout)
        self.hearing = RangeBus(spec.brain)
        self.recorders = recorders
        # Whether DDS leaves out this process's own robots' messages (local endpoints ignored): then the robots
        # hand them to hear_own, and neither their writers nor this host's readers count each other as matched.
        self.own_ear = own_ear
        self.started = False
        # Whether this process has said hello: the world counts on it from then on. A reader that joins the
        # knowledge topics later (any node) makes short() non-empty again until the robots' writers match it,
        # and must not make this process drop the step-0 batch: its robots would miss step 0.
        self.greeted = False
        # Set by agents_main: whether the world's configuration was heard and equals this process's
        # (graph.TrialEndWatch); no hello before it, so a process with another configuration never joins.
        self.start_gate: Callable[[], bool] | None = None
        self.step = -1
        self.clock_step = -1  # the world's newest step: /clock (per-robot), an authenticated batch (batch); -1: none
        self.commands: dict[int, Command] = {}
        self.bad_batches = 0  # observation batches refused as malformed (the first one is logged)
        # With the trial key a batch that passed its code is the world's own: its step is the world's
        # clock, so a process that missed batches (a flood) rejoins at the next one it takes.
        self.authenticated = key is not None
        query_limit, response_limit = auth.knowledge_size_limits(self.names)
        readers = qos.knowledge_readers(self.n_robots)
        self.sub_query = auth.checked_subscription(self, ros.KnowledgeQuery, topics.QUERY, self.on_query, readers,
                                                   key, self.refuse, query_limit)
        self.sub_response = auth.checked_subscription(self, ros.KnowledgeResponse, topics.RESPONSE,
                                                      self.on_response, readers, key, self.refuse, response_limit)
        self.pub = self.sub = None
        if batch:  # signed with the trial key; the world's batches checked before they are deserialised
            self.pub = auth.SignedPublisher(self.create_publisher(ros.CommandBatch, topics.COMMANDS, qos.BATCH), key)
            self.sub = auth.checked_subscription(self, ros.ObservationBatch, topics.OBSERVATIONS, self.on_batch,
                                                 qos.OBSERVATIONS, key, self.refuse, screen=self.screen_batch)
        else:
            self.create_subscription(ClockMessage, topics.CLOCK, self.on_clock, qos.RECORDED)
        self.dt_ns = max(1, int(round(spec.world.dt * 1e9)))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.hello_timer = self.create_timer(HELLO_PERIOD, self.on_hello_timer, clock=steady)
        self.create_timer(BARRIER_CHECK_PERIOD, self.release, clock=steady)
        # A start-up that does not connect says what it waits for, every WAITING_REPORT_PERIOD s until step 0.
        self.waiting_timer = self.create_timer(WAITING_REPORT_PERIOD, self.on_waiting_timer, clock=steady)

    def attach(self, robots: list[AgentNode]) -> None:
        self.robots = list(robots)
        self.by_index = dict(zip(self.indices, self.robots, strict=True))

    # -------------------------------------------------------------- start-up

    def readers_needed(self) -> int:
        """Readers each robot's knowledge writers must have matched: this host, the recorders, and every
        other reader the graph shows (the world checks the exact count in the hellos, batch transport)."""
        return max(1 + self.recorders, self.count_subscribers(topics.QUERY), self.count_subscribers(topics.RESPONSE))

    def short(self) -> list[str]:
        """What this process still lacks before it can start, in a few words each ([] once connected)."""
        out = []
        writers = self.n_robots - len(self.indices) if self.own_ear else self.n_robots
        for what, sub in (("query", self.sub_query), ("response", self.sub_response)):
            if sub.get_publisher_count() < writers:
                out.append(f"{what} writers {sub.get_publisher_count()}/{writers}")
        if self.sub is not None and self.sub.get_publisher_count() < 1:
            out.append("the world's observations not matched")
        needed = self.readers_needed()
        lagging = [(robot.get_name(), what) for robot in self.robots if (what := robot.waiting_for(needed))]
        if lagging:
            listed = "; ".join(f"{name}: {what}" for name, what in lagging[:3])
            out.append(f"{len(lagging)} of {len(self.robots)} robots not connected ({listed}"
                       f"{'; ...' if len(lagging) > 3 else ''})")
        if not out and self.start_gate is not None and not self.start_gate():
            out.append("the world's configuration")
        return out

    def on_hello_timer(self) -> None:
        if self.started:
            self.destroy_timer(self.hello_timer)
            return
        if not self.robots or self.short():
            return
        if self.pub is None:  # per-robot transport: each robot now reads its observation
            self.started = True
            self.destroy_timer(self.hello_timer)
            for robot in self.robots:
                robot.listen()
            return
        readers = [robot.knowledge_readers() for robot in self.robots]
        self.pub.publish(batch_convert.command_batch_to_ros(CommandBatch.hello(self.get_name(), self.indices,
                                                                               readers)))
        self.greeted = True

    def on_waiting_timer(self) -> None:
        if self.step >= 0:
            self.destroy_timer(self.waiting_timer)
            return
        report = "; ".join(self.short()) or "every robot connected; no observation from the world yet"
        self.logger.warning(f"still waiting to start: {report}")

    # -------------------------------------------------------------- knowledge

    def refuse(self, reason: str, count: int = 1) -> None:
        """A message every robot of the process heard and refuses (each counts it, as each would have)."""
        for robot in self.robots:
            robot.brain.refuse(reason, count)

    def on_query(self, message: ros.KnowledgeQuery) -> None:
        self.hear(convert.query_from_ros(message))

    def on_response(self, message: ros.KnowledgeResponse) -> None:
        if len(message.subtree) > MAX_SUBTREE_LENGTH:
            # Refused before it is buffered: an oversized string never sits in the inbox.
            self.refuse("transport: subtree string longer than the codec's limit")
            return
        self.hear(convert.response_from_ros(message))

    def hear(self, message: KnowledgeMessage, release: bool = True) -> None:
        timeline.mark("knowledge.delivery")
        problem = (validation.knowledge_problem(message, self.trial_robots, self.n_robots)
                   or self.barrier.hear(message, sender_of(message)))
        if problem:
            self.refuse(problem)
            return
        if release:
            self.release()

    def hear_own(self, message: KnowledgeMessage) -> None:
        """A message one of this process's robots has just published (``own_ear``), heard as from the wire.

        Nothing is released here: the robots are being stepped, and the next step also waits for the
        world's next observations.
        """
        self.hear(message, release=False)

    # -------------------------------------------------------------- the step

    def on_clock(self, message: ClockMessage) -> None:
        stamp = message.clock.sec * 1_000_000_000 + message.clock.nanosec
        self.clock_step = max(self.clock_step, stamp // self.dt_ns)

    def observe(self, index: int, observation: Observation, checked: bool = False, release: bool = True) -> None:
        """Robot ``index``'s observation (its ``knowledge_sent``: what every robot sent in the step before).

        ``checked``: ``validation.observation_problem`` is known to find nothing (the whole batch was
        checked with ``validation.observations_clean``); the lockstep window is still each robot's.
        """
        problem = "" if checked else validation.observation_problem(observation, self.n_robots,
                                                                    observation.knowledge_sent)
        problem = f"transport: {problem}" if problem else self.barrier.observe(index, observation, self.clock_step)
        if problem:
            self.by_index[index].brain.refuse(problem)
        elif release:
            self.release()

    def release(self) -> None:
        """Step every robot whose barrier is passed (called on each message, observation and timer tick)."""
        for release in self.barrier.ready():
            self.take(release)

    def take(self, release: Release) -> None:
        if release.timed_out:
            self.logger.warning(
                f"step {release.step}: {release.held} of {release.expected} knowledge messages after "
                f"{self.barrier.timeout:g} s; going on without the rest")
        for reason, count in release.refusals:
            self.refuse(reason, count)
        # Each robot gets the messages from senders in its range only, as in the in-process engine: its brain
        # would ignore the others, and at N = 1000 hearing every message was most of a robot's step.
        heard = self.hearing.heard_by([observation for _, observation in release.robots], release.messages)
        for (index, observation), messages in zip(release.robots, heard, strict=True):
            robot = self.by_index[index]
            if release.timed_out:  # reported like a refusal: the step ran without all its messages
                robot.brain.refuse(BARRIER_TIMEOUT_REASON)
            robot.step(observation, messages)

    def send_command(self, index: int, command: Command) -> None:
        """A robot's command; the batch goes out once every robot of this process has given its own."""
        if command.step != self.step or self.pub is None:
            return  # for a step the world has left
        self.commands[index] = command
        if len(self.commands) == len(self.robots):
            timeline.mark("agents.commands")
            self.pub.publish(batch_convert.command_batch_to_ros(
                CommandBatch.of(self.step, self.get_name(), self.indices, [self.commands[i] for i in self.indices])))
            timeline.mark("agents.commanded")
            self.commands = {}

    def screen_batch(self, data: bytes) -> str:
        """A batch of a step this process has taken (a replay) is refused from its bytes, before its code."""
        step = batch_convert.step_of_serialised(data)
        return REPLAYED_BATCH if step is not None and step <= self.step else ""

    def on_batch(self, message: ros.ObservationBatch) -> None:
        timeline.mark("agents.observations")
        if not self.robots or self.step < 0 and not self.greeted and self.short():
            return  # not connected yet (a restarted process): as if not subscribed
        batch = batch_convert.observation_batch_from_ros(message)
        problem = batch.check(self.n_robots)
        if problem:
            self.bad_batches += 1
            if self.bad_batches == 1:
                self.logger.warning(f"observation batch for step {batch.step}: {problem}; ignored")
            return
        if batch.step <= self.step:
            return  # a repeat (screen_batch refuses those it reads from the bytes)
        clock = batch.step if self.authenticated else -1
        window = validation.observation_window(batch.step, self.step, clock)
        if window:  # without a key: a step far ahead would make every later genuine batch look like a repeat
            self.refuse(f"transport: {window}")
            return
        self.started = True
        self.step = batch.step
        if self.authenticated:
            self.clock_step = batch.step
        self.commands = {}
        observations = batch.observations(self.indices)
        # One check for the whole batch; only if it finds something does each robot check (and refuse) its own.
        checked = validation.observations_clean(observations, self.n_robots)
        for index, observation in zip(self.indices, observations, strict=True):
            self.observe(index, observation, checked, release=False)
        self.release()
