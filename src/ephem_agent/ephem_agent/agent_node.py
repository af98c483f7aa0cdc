"""The ROS shell of a robot: an rclpy node that publishes what its brain decides.

Each robot has its own name and its own publishers: ``/knowledge/query`` and
``/knowledge/response`` (so a message's publisher is the robot it names),
``/knowledge/states`` (every robot's states, the topic the recorder reads),
``/robot_<i>/knowledge`` (its own states, for people and tools) and
``/robot_<i>/tree``. It hears nothing itself:
its agents process's host node (ephem_agent.host_node) reads the knowledge
topics once for all its robots, runs the lockstep barrier, and calls
:meth:`AgentNode.step` with the robot's observation and the step's messages.
With the per-robot transport the robot also reads its own
``/robot_<i>/observation`` (handed to the host's barrier) and publishes its
own ``/robot_<i>/command``.
"""

from __future__ import annotations

from typing import Any, Protocol

from rclpy.node import Node
from rclpy.qos import QoSProfile
from std_msgs.msg import String

from ephem_interfaces import msg as ros

from ephem_core.ros import convert
from ephem_core.ros import auth, graph, qos, timeline
from ephem_core import topics
from ephem_agent.brain import Brain
from ephem_core.config.trial import TrialSpec
from ephem_core.messages import Command, KnowledgeMessage, KnowledgeQuery, Observation, numbered


class RobotHost(Protocol):
    """What a robot node needs of its process's host (ephem_agent.host_node.AgentsHost)."""

    recorders: int  # recorder nodes every robot's state writer must reach before step 0
    own_ear: bool  # DDS leaves out the process's own messages: hand each to hear_own

    def hear_own(self, message: KnowledgeMessage) -> None:
        """A knowledge message this robot published, for the process's other robots."""

    def observe(self, index: int, observation: Observation) -> None:
        """Per-robot transport: robot ``index``'s observation, for the lockstep barrier."""

    def send_command(self, index: int, command: Command) -> None:
        """Batch transport: robot ``index``'s command, for the process's command batch."""


class AgentNode(Node):
    def __init__(self, settings: TrialSpec, index: int, seed: int, host: RobotHost, key: bytes | None = None,
                 batch: bool = True):
        name = settings.robot_names[index]
        # No parameter services: they are 6 DDS services per node (12 endpoints), most of a robot
        # node's memory and discovery traffic, and a robot's parameters are fixed by its trial anyway.
        # No type description service either (graph.NO_TYPE_DESCRIPTION_SERVICE).
        super().__init__(name, parameter_overrides=[graph.NO_TYPE_DESCRIPTION_SERVICE],
                         start_parameter_services=False)
        self.index = index
        self.host = host
        self.brain = Brain(name, settings.kinds[index], settings.brain, settings.arena, seed)
        # The trial key (ephem_core.trial_key): what this robot publishes is signed; None: unauthenticated.
        self.key = key
        self.recorders = host.recorders
        self.pub_command = None if batch else self.signed(ros.Command, topics.command(name), qos.STEP)
        self.pub_query = self.signed(ros.KnowledgeQuery, topics.QUERY, qos.KNOWLEDGE)
        self.pub_response = self.signed(ros.KnowledgeResponse, topics.RESPONSE, qos.KNOWLEDGE)
        self.pub_states = self.signed(ros.KnowledgeState, topics.STATES, qos.KNOWLEDGE)  # the recorder's
        self.pub_state = self.signed(ros.KnowledgeState, topics.knowledge(name), qos.RECORDED)
        self.pub_latest = self.signed(ros.KnowledgeState, topics.knowledge_latest(name), qos.LATCHED)
        self.pub_tree = self.create_publisher(String, topics.tree(name), qos.LATCHED)
        self.states = 0  # knowledge states published: the next one's sequence number
        self.tree_text = ""
        self.publish_tree()

    def signed(self, msg_type: type[Any], topic: str, profile: QoSProfile) -> auth.SignedPublisher:
        return auth.SignedPublisher(self.create_publisher(msg_type, topic, profile), self.key)

    # -------------------------------------------------------------- start-up

    def knowledge_readers(self) -> int:
        """Readers matched by both knowledge writers of this robot (the fewer), its own host's counted
        when it hears this robot in-process (``own_ear``)."""
        return min(self.pub_query.publisher.get_subscription_count(),
                   self.pub_response.publisher.get_subscription_count()) + int(self.host.own_ear)

    def waiting_for(self, readers: int) -> str:
        """What this robot's writers still lack ("" when nothing); ``readers``: what the knowledge writers need.

        A message a writer publishes before it has matched a reader is lost to that (volatile) reader.
        """
        short = []
        if self.knowledge_readers() < readers:
            short.append(f"knowledge readers {self.knowledge_readers()}/{readers}")
        if self.pub_states.get_subscription_count() < self.recorders:
            short.append(f"state readers {self.pub_states.get_subscription_count()}/{self.recorders}")
        if self.pub_command is not None and self.pub_command.get_subscription_count() < 1:
            short.append("command reader 0/1")
        return ", ".join(short)

    def listen(self) -> None:
        """Per-robot transport, once the host found the process connected: read this robot's observation
        (which is what the world waits for before step 0)."""
        auth.checked_subscription(self, ros.Observation, topics.observation(self.get_name()), self.on_observation,
                                  qos.STEP, self.key, self.brain.refuse)

    def on_observation(self, message: ros.Observation) -> None:
        self.host.observe(self.index, convert.observation_from_ros(message))

    # -------------------------------------------------------------- the step

    def step(self, observation: Observation, inbox: list[KnowledgeMessage]) -> None:
        """Tick the brain on the step's observation and messages (in canonical order: the barrier's
        ``Release.messages``); publish what it sends, its state and command."""
        command, outbox, states = self.brain.step(observation, inbox, ordered=True)
        for message in outbox:
            publisher = self.pub_query if isinstance(message, KnowledgeQuery) else self.pub_response
            timeline.mark("knowledge.publish")
            publisher.publish(convert.knowledge_to_ros(message))
            if self.host.own_ear:
                self.host.hear_own(message)
            timeline.mark("knowledge.published")
        if states:
            messages = [convert.state_to_ros(state) for state in numbered(states, self.states)]
            self.states += len(states)
            for message in messages:
                self.pub_states.publish(message)
                self.pub_state.publish(message)
            self.pub_latest.publish(messages[-1])
            self.publish_tree()
        command.states_published = self.states
        if self.pub_command is None:
            self.host.send_command(self.index, command)
        else:
            self.pub_command.publish(convert.command_to_ros(command))

    def publish_tree(self) -> None:
        text = self.brain.tree_text()
        if text != self.tree_text:
            self.tree_text = text
            self.pub_tree.publish(String(data=text))

    def recorded_publishers(self) -> list[auth.SignedPublisher]:
        """What the recorder must have acknowledged before this robot's process exits (spin.wait_all_acked)."""
        return [self.pub_states, self.pub_query, self.pub_response]

    def destroy_node(self) -> None:
        self.brain.close()
        # Named, not super(): rclpy leaves destroy_node unannotated, and mypy takes a call through
        # super() for this class's own (which the untyped_calls_exclude for rclpy does not cover).
        Node.destroy_node(self)
