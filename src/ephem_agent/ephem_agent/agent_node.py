"""The ROS shell of a robot: an rclpy node that feeds its brain and publishes what it decides.

Lockstep (docs/lockstep.md): an observation for step k says how many
knowledge messages were sent in step k-1. The node ticks its brain only
once it holds all of them (or ``barrier_timeout`` seconds have passed), then
publishes its knowledge messages, its knowledge state (when changed), its
tree (when changed) and finally its command for step k. The brain itself
sorts the inbox canonically, so the arrival order over DDS cannot matter.
Its knowledge readers are best-effort: a lost delivery is repaired by the
senders' copies (ephem_agent.resend), which the inbox drops (ephem_agent.inbox).
"""

from __future__ import annotations

import functools
import random
import time
from collections.abc import Callable
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String

from ephem_interfaces import msg as ros

from ephem_core.ros import convert
from ephem_core.ros import auth, graph, qos, timeline
from ephem_core import topics
from ephem_agent.brain import Brain
from ephem_agent.inbox import Inbox
from ephem_agent.resend import Resender, drop_fraction
from ephem_core.cli import BARRIER_TIMEOUT
from ephem_agent.codec import MAX_LENGTH as MAX_SUBTREE_LENGTH
from ephem_agent.match_watch import MatchWatch, stall_seconds
from ephem_core.config.trial import TrialSpec
from ephem_core.messages import Command, KnowledgeMessage, KnowledgeQuery, KnowledgeResponse, Observation
from ephem_core import validation
from ephem_core.integrity import BARRIER_TIMEOUT_REASON



@functools.lru_cache(maxsize=8)
def knowledge_reader(from_ros: Callable[[Any], KnowledgeMessage], robots: frozenset[str], n_robots: int
                     ) -> Callable[[Any], tuple[KnowledgeMessage, str]]:
    """A received knowledge message -> (its core message, ``validation.knowledge_problem`` of it).

    One function per trial's robots and message type, so every robot node of
    a process hands the same one to its subscription and shares its results
    (``ephem_core.ros.read_once``): the check depends on the message and the
    trial's robots only, not on the robot that received it.
    """
    def read(message: Any) -> tuple[KnowledgeMessage, str]:
        core = from_ros(message)
        return core, validation.knowledge_problem(core, robots, n_robots)

    return read


def ready_check_period(robots: int) -> float:
    """Seconds between a robot's start-up checks: 20 Hz for small swarms, slower as matching takes longer.

    Every robot polls its own matches; 500 robots of a process at 20 Hz were
    10 000 Python callbacks a second, competing with the DDS threads doing the
    matching (minutes at N >= 500), for a start-up that then takes longer.
    """
    return max(0.05, 0.001 * robots)


class AgentNode(Node):
    def __init__(self, settings: TrialSpec, index: int, seed: int, barrier_timeout: float = BARRIER_TIMEOUT,
                 recorder: int = 0, clock_of: Node | None = None,
                 send_command: Callable[[int, Command], None] | None = None, key: bytes | None = None,
                 size_limits: tuple[int, int] | None = None, recorder_gate: graph.SubscribedGate | None = None,
                 match_watch: MatchWatch | None = None):
        name = settings.robot_names[index]
        # No parameter services: they are 6 DDS services per node (12 endpoints),
        # most of a robot node's memory and discovery traffic, and a robot's
        # parameters are fixed by its trial anyway.
        # Simulated time (per-robot transport): the node's clock follows
        # /clock. Nodes sharing a process share one /clock subscription
        # (``clock_of``, the first node's time source drives every clock
        # attached to it): 50 subscriptions would cost 50 Python callbacks per
        # step. With the batch transport (``send_command``, a host node drives
        # the robot) the step of each observation is the robot's time and
        # nothing reads the node's clock: no /clock at all, which saves the
        # process a DDS wake-up and a loop over its robots' clocks every step.
        hosted = send_command is not None
        # No type description service either (graph.NO_TYPE_DESCRIPTION_SERVICE).
        super().__init__(name, parameter_overrides=[Parameter("use_sim_time", value=clock_of is None and not hosted),
                                                    graph.NO_TYPE_DESCRIPTION_SERVICE],
                         start_parameter_services=False)
        if clock_of is not None and not hosted:
            clock_of._time_source.attach_clock(self.get_clock())
        self.hosted = hosted
        self.index_of = {robot: i for i, robot in enumerate(settings.robot_names)}
        self.robot_names = frozenset(settings.robot_names)
        self.dt_ns = max(1, int(round(settings.world.dt * 1e9)))
        self.brain = Brain(name, settings.kinds[index], settings.brain, settings.arena, seed)
        self.barrier_timeout = barrier_timeout
        self.pending: Observation | None = None
        self.pending_sent: list[int] = []  # per robot: messages it sent in the pending step - 1
        self.pending_since = 0.0
        self.last_step = -1
        self.inbox = Inbox()
        self.resender = Resender(time.monotonic())
        drop = drop_fraction()
        self.drop = (random.Random(seed), drop) if drop > 0 else None
        self.barrier_timeouts = 0
        self.tree_text = ""

        # The batch transport (docs/lockstep.md): the agents process's host node
        # hands this robot its observation and sends its command with the others'.
        self.index = index
        self.send_command = send_command
        # The trial key (ephem_core.trial_key): what this robot publishes is signed, what it reads is
        # checked (size, then code) before it is deserialised; None: unauthenticated.
        self.key = key
        query_limit, response_limit = size_limits or auth.knowledge_size_limits(settings.robot_names)
        self.pub_command = None
        if send_command is None:  # --transport per-robot
            self.pub_command = self.signed(ros.Command, topics.command(name), qos.STEP)
        self.pub_query = self.signed(ros.KnowledgeQuery, topics.QUERY, qos.KNOWLEDGE)
        self.pub_response = self.signed(ros.KnowledgeResponse, topics.RESPONSE, qos.KNOWLEDGE)
        self.pub_state = self.signed(ros.KnowledgeState, topics.knowledge(name), qos.RECORDED)
        self.pub_latest = self.signed(ros.KnowledgeState, topics.knowledge_latest(name), qos.LATCHED)
        self.pub_tree = self.create_publisher(String, topics.tree(name), qos.LATCHED)
        self.size_limits = (query_limit, response_limit)
        self.subscribe_knowledge(query=True)
        self.subscribe_knowledge(query=False)
        # Wall-clock timers: with use_sim_time a default timer runs on /clock,
        # which stands still exactly when these are needed (before step 0,
        # and while the world waits for this robot).
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if not hosted:  # the host runs one barrier timer for all its robots
            self.create_timer(0.05, self.on_barrier_timer, clock=steady)
        self.publish_tree()
        # Ready = every reader of what this robot publishes is matched (all
        # robots and the recorder on the knowledge topics, the recorder on
        # its knowledge state). Only then does it subscribe to its
        # observation, which is what the world waits for before step 0: no
        # message of the trial is sent before its readers are connected.
        self.listeners = len(settings.robot_names) + int(recorder)  # recorder: how many recorder nodes to wait for
        self.recorder = int(recorder)
        # The robots of a process share one graph view: the shared topics are looked up once, not once each
        # (with N robots that was N lookups of N endpoints each; 10 s of start-up per process at N = 200).
        self.recorder_gate = recorder_gate or graph.SubscribedGate(graph.RECORDER, self.recorder)
        # And one view of how far each kind of endpoint got: a lost match is repaired (match_watch.py).
        self.match_watch = match_watch or MatchWatch(stall_seconds(len(settings.robot_names)))
        self.ready = False
        self.ready_timer = self.create_timer(ready_check_period(len(settings.robot_names)), self.on_ready_check,
                                             clock=steady)

    def signed(self, msg_type, topic: str, profile) -> auth.SignedPublisher:
        return auth.SignedPublisher(self.create_publisher(msg_type, topic, profile), self.key)

    def match_counts(self) -> dict[str, tuple[int, int]]:
        """Per kind of endpoint: (matched, needed) remote ends before this robot can start."""
        robots = len(self.index_of)
        counts = {"query readers": (self.pub_query.get_subscription_count(), self.listeners),
                  "response readers": (self.pub_response.get_subscription_count(), self.listeners),
                  "query writers": (self.sub_query.get_publisher_count(), robots),
                  "response writers": (self.sub_response.get_publisher_count(), robots),
                  "state readers": (self.pub_state.get_subscription_count(), self.recorder)}
        if self.pub_command is not None:
            counts["command readers"] = (self.pub_command.get_subscription_count(), 1)
        return counts

    def connected(self, counts: dict[str, tuple[int, int]] | None = None) -> bool:
        """Every reader of what this robot publishes is matched, and so is every robot's writer it reads.

        Both ends: DDS matches a pair on each side separately, and a message
        that reaches a reader before the reader has matched its writer is
        lost to a volatile reader (seen with 200 robots: the barrier then
        waits for a message that never comes).
        """
        counts = self.match_counts() if counts is None else counts
        return (all(have >= need for have, need in counts.values())
                and (not self.recorder  # the recorder node itself, not any reader (docs/robustness.md)
                     or self.recorder_gate.subscribed(self, [topics.QUERY, topics.RESPONSE,
                                                             topics.knowledge(self.get_name())])))

    def waiting_for(self) -> str:
        """What :meth:`connected` still lacks, in a few words ("" once ready): the start-up report's line."""
        if self.ready:
            return ""
        short = [f"{what} {have}/{need}" for what, (have, need) in self.match_counts().items() if have < need]
        if not short and self.recorder:
            short.append(f"the recorder node {graph.RECORDER!r} on the knowledge topics")
        return ", ".join(short)

    def on_ready_check(self) -> None:
        counts = self.match_counts()
        # Every check is reported, the one at which this robot connects too: a process whose other robots
        # all connected in the check that first saw their last match would otherwise never show the watch
        # that count, and a robot stuck one short of it would never be repaired (N = 200, session 6).
        stuck = self.match_watch.stuck(self.get_name(), counts)
        if self.connected(counts):
            self.destroy_timer(self.ready_timer)
            self.ready = True
            if self.pub_command is not None:
                auth.checked_subscription(self, ros.Observation, topics.observation(self.get_name()),
                                          self.on_observation, qos.STEP, self.key, self.brain.refuse)
            return
        for kind in stuck:
            have, need = counts[kind]
            self.get_logger().warning(f"{kind} {have}/{need}, unchanged for {self.match_watch.stall:g} s while "
                                      f"this process's other robots reached {self.match_watch.best[kind]}: a match "
                                      "lost on one side; the endpoint is recreated (match_watch.py)")
            self.recreate(kind)

    def recreate(self, kind: str) -> None:
        """Destroy one endpoint and create it afresh (before step 0: nothing was sent on it yet)."""
        if kind.endswith("writers"):  # our reader lacks a writer: recreate the reader
            old = self.sub_query if kind.startswith("query") else self.sub_response
            self.destroy_subscription(old)
            self.subscribe_knowledge(query=kind.startswith("query"))
            return
        name = self.get_name()
        made = {"query readers": ("pub_query", ros.KnowledgeQuery, topics.QUERY, qos.KNOWLEDGE),
                "response readers": ("pub_response", ros.KnowledgeResponse, topics.RESPONSE, qos.KNOWLEDGE),
                "state readers": ("pub_state", ros.KnowledgeState, topics.knowledge(name), qos.RECORDED),
                "command readers": ("pub_command", ros.Command, topics.command(name), qos.STEP)}[kind]
        attribute, msg_type, topic, profile = made
        self.destroy_publisher(getattr(self, attribute).publisher)
        setattr(self, attribute, self.signed(msg_type, topic, profile))

    def subscribe_knowledge(self, query: bool) -> None:
        """This robot's own reader of the knowledge queries (``query``) or responses."""
        readers = qos.knowledge_readers(len(self.index_of))  # bounds a flood's memory (qos.py)
        query_limit, response_limit = self.size_limits
        # Checked and read once per process for all its robots (shared=True, ephem_core.ros.read_once): each
        # message reaches every robot node of the process as the same bytes.
        n = len(self.index_of)
        if query:
            self.sub_query = auth.checked_subscription(self, ros.KnowledgeQuery, topics.QUERY, self.on_query,
                                                       readers, self.key, self.brain.refuse, query_limit, shared=True,
                                                       read=knowledge_reader(convert.query_from_ros,
                                                                             self.robot_names, n))
        else:
            self.sub_response = auth.checked_subscription(self, ros.KnowledgeResponse, topics.RESPONSE,
                                                          self.on_response, readers, self.key, self.brain.refuse,
                                                          response_limit, shared=True,
                                                          read=knowledge_reader(convert.response_from_ros,
                                                                                self.robot_names, n))

    # -------------------------------------------------------------- callbacks

    def on_query(self, read: tuple[KnowledgeQuery, str]) -> None:
        timeline.mark("knowledge.delivery")
        message, problem = read
        self.hold(message, message.asker, problem)

    def on_response(self, read: tuple[KnowledgeResponse, str]) -> None:
        timeline.mark("knowledge.delivery")
        message, problem = read
        if len(message.subtree) > MAX_SUBTREE_LENGTH:
            # Refused before it is buffered: an oversized string never sits in the inbox.
            self.brain.refuse("transport: subtree string longer than the codec's limit")
            return
        self.hold(message, message.responder, problem)

    def hold(self, message: KnowledgeMessage, sender: str, problem: str) -> None:
        """Keep a heard message for the step after the one it was sent in (ephem_agent.inbox).

        ``problem``: ``validation.knowledge_problem`` of the message (the process's robots share it).
        """
        if self.drop is not None and self.drop[0].random() < self.drop[1]:
            return  # lost on the way (fault injection)
        if not problem:
            collecting = self.pending.step if self.pending is not None else (
                self.last_step + 1 if self.last_step >= 0 else -1)
            problem = self.inbox.add(message, sender, collecting)
        if problem:
            self.brain.refuse(problem)
            return
        self.try_step()

    def on_observation(self, message: ros.Observation) -> None:
        self.observe(convert.observation_from_ros(message))

    def observe(self, observation: Observation, checked: bool = False) -> None:
        """The world's observation for a step (its ``knowledge_sent``: what every robot sent in the one before).

        ``checked``: ``validation.observation_problem`` is known to find nothing (the host checked the
        whole batch with ``validation.observations_clean``); the lockstep window is still this robot's.
        """
        last = max(self.last_step, self.pending.step if self.pending is not None else -1)
        if observation.step <= last:
            return  # a repeat of a step already done or pending (the first one stays)
        # Checked before the brain sees it, whatever transport brought it: lengths, ranges,
        # and the lockstep window (a step far ahead of the world's /clock idled the robot).
        clock_step = -1 if self.hosted else self.get_clock().now().nanoseconds // self.dt_ns  # -1: no /clock
        problem = (("" if checked else validation.observation_problem(observation, len(self.index_of),
                                                                      observation.knowledge_sent))
                   or validation.observation_window(observation.step, last, clock_step))
        if problem:
            self.brain.refuse(f"transport: {problem}")
            return
        now = time.monotonic()
        self.resender.observed(observation.step, now)
        if self.pending is None:
            self.pending_since = now
        # else: the world moved on without us (we were too slow or restarted);
        # take the newer step, and keep the barrier clock running.
        self.pending = observation
        self.pending_sent = observation.knowledge_sent
        self.try_step()

    def on_barrier_timer(self) -> None:
        now = time.monotonic()
        if self.resender.due(now):  # the world stands still: someone may lack one of our messages
            copies = self.resender.resend(now)
            if self.resender.rounds <= 3 or self.resender.rounds % 100 == 0:
                self.get_logger().info(f"no new step for a while: {copies} knowledge messages sent again "
                                       f"(round {self.resender.rounds}, ephem_agent.resend)")
        if self.pending is not None and now - self.pending_since > self.barrier_timeout:
            held = len(self.inbox.announced(self.pending.step - 1, self.pending_sent, self.index_of)[0])
            self.get_logger().warning(
                f"step {self.pending.step}: {held} of {self.pending.knowledge_expected} knowledge "
                f"messages after {self.barrier_timeout} s; going on without the rest"
            )
            self.barrier_timeouts += 1
            # Reported like a refusal: the step ran without all its messages, the trial is perturbed.
            self.brain.refuse(BARRIER_TIMEOUT_REASON)
            self.try_step(force=True)

    # -------------------------------------------------------------- the step

    def try_step(self, force: bool = False) -> None:
        obs = self.pending
        if obs is None:
            return
        collected = obs.step - 1
        if not force and self.inbox.held(collected) < obs.knowledge_expected:
            return  # cannot be complete yet: no scan per arriving message (that is M^2 in a busy step)
        if not force and len(self.inbox.announced(collected, self.pending_sent, self.index_of)[0]) \
                < obs.knowledge_expected:
            return
        inbox, refusals = self.inbox.take(collected, self.pending_sent, self.index_of)
        for reason, count in refusals:
            self.brain.refuse(reason, count)
        self.pending = None
        self.last_step = obs.step
        command, outbox, states = self.brain.step(obs, inbox)
        for message in outbox:
            publisher = self.pub_query if isinstance(message, KnowledgeQuery) else self.pub_response
            timeline.mark("knowledge.publish")
            ros_message = convert.knowledge_to_ros(message)
            publisher.publish(ros_message)
            self.resender.published(message.step, publisher, ros_message)
            timeline.mark("knowledge.published")
        if states:
            messages = [convert.state_to_ros(state) for state in states]
            for message in messages:
                self.pub_state.publish(message)
            self.pub_latest.publish(messages[-1])
            self.publish_tree()
        if self.pub_command is None:
            self.send_command(self.index, command)
        else:
            self.pub_command.publish(convert.command_to_ros(command))

    def publish_tree(self) -> None:
        text = self.brain.tree_text()
        if text != self.tree_text:
            self.tree_text = text
            self.pub_tree.publish(String(data=text))

    def wait_recorded_acked(self, deadline: float) -> None:
        """Block until the recorder acknowledged this robot's recorded messages, or ``deadline`` (monotonic s).

        Reliable data a reader has not acknowledged dies with its writer: an
        agents process that exits at once on the end of the trial would lose
        its last knowledge states on a loaded machine (the world does the same
        for its own topics before it announces the end).
        """
        for publisher in (self.pub_state, self.pub_latest, self.pub_query, self.pub_response):
            left = max(0.0, deadline - time.monotonic())  # past the deadline: a look, no wait
            if not publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                self.get_logger().warning(f"{publisher.topic_name}: not acknowledged by every reader at the end "
                                          f"of the trial; what they lack is lost with this process")

    def destroy_node(self) -> None:
        self.brain.close()
        super().destroy_node()
