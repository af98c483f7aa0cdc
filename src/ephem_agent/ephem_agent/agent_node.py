"""The ROS shell of a robot: an rclpy node that feeds its brain and publishes what it decides.

Lockstep (docs/lockstep.md): an observation for step k says how many
knowledge messages were sent in step k-1. The node ticks its brain only
once it holds all of them (or ``barrier_timeout`` seconds have passed), then
publishes its knowledge messages, its knowledge state (when changed), its
tree (when changed) and finally its command for step k. The brain itself
sorts the inbox canonically, so the arrival order over DDS cannot matter.
"""

from __future__ import annotations

import time

from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String

from ephem_interfaces import msg as ros

from . import ros_messages as convert
from . import ros_qos as qos
from . import topics
from .brain import Brain
from .experiment import TrialSettings
from .messages import KnowledgeMessage, Observation

# Knowledge messages are accepted only for steps this close to the robot's
# own: a flood stamped far in the past or future cannot grow the buffer.
STEP_WINDOW = 2
MAX_MESSAGES_PER_STEP = 100_000


class AgentNode(Node):
    def __init__(self, settings: TrialSettings, index: int, seed: int, barrier_timeout: float = 5.0):
        name = settings.robot_names[index]
        super().__init__(name, parameter_overrides=[Parameter("use_sim_time", value=True)])
        self.robot_names = set(settings.robot_names)
        self.brain = Brain(name, settings.kinds[index], settings.brain, settings.arena, seed)
        self.barrier_timeout = barrier_timeout
        self.pending: Observation | None = None
        self.pending_since = 0.0
        self.last_step = -1
        self.inbox: dict[int, dict[tuple[str, int], KnowledgeMessage]] = {}
        self.dropped = 0
        self.barrier_timeouts = 0
        self.tree_text = ""

        self.pub_command = self.create_publisher(ros.Command, topics.command(name), qos.STEP)
        self.pub_query = self.create_publisher(ros.KnowledgeQuery, topics.QUERY, qos.KNOWLEDGE)
        self.pub_response = self.create_publisher(ros.KnowledgeResponse, topics.RESPONSE, qos.KNOWLEDGE)
        self.pub_state = self.create_publisher(ros.KnowledgeState, topics.knowledge(name), qos.RECORDED)
        self.pub_tree = self.create_publisher(String, topics.tree(name), qos.LATCHED)
        self.create_subscription(ros.Observation, topics.observation(name), self.on_observation, qos.STEP)
        self.create_subscription(ros.KnowledgeQuery, topics.QUERY, self.on_query, qos.KNOWLEDGE)
        self.create_subscription(ros.KnowledgeResponse, topics.RESPONSE, self.on_response, qos.KNOWLEDGE)
        self.create_timer(0.05, self.on_barrier_timer)
        self.publish_tree()

    # -------------------------------------------------------------- callbacks

    def on_query(self, message: ros.KnowledgeQuery) -> None:
        self.hold(convert.query_from_ros(message), message.asker)

    def on_response(self, message: ros.KnowledgeResponse) -> None:
        self.hold(convert.response_from_ros(message), message.responder)

    def hold(self, message: KnowledgeMessage, sender: str) -> None:
        step = message.step
        if sender not in self.robot_names or abs(step - self.last_step) > STEP_WINDOW:
            self.dropped += 1
            return
        bucket = self.inbox.setdefault(step, {})
        key = (sender, message.seq)
        if key in bucket or len(bucket) >= MAX_MESSAGES_PER_STEP:
            self.dropped += 1
            return
        bucket[key] = message
        self.try_step()

    def on_observation(self, message: ros.Observation) -> None:
        if message.step <= self.last_step:
            return  # a repeat of a step already done
        self.pending = convert.observation_from_ros(message)
        self.pending_since = time.monotonic()
        self.try_step()

    def on_barrier_timer(self) -> None:
        if self.pending is not None and time.monotonic() - self.pending_since > self.barrier_timeout:
            held = len(self.inbox.get(self.pending.step - 1, {}))
            self.get_logger().warning(
                f"step {self.pending.step}: {held} of {self.pending.knowledge_expected} knowledge "
                f"messages after {self.barrier_timeout} s; going on without the rest"
            )
            self.barrier_timeouts += 1
            self.try_step(force=True)

    # -------------------------------------------------------------- the step

    def try_step(self, force: bool = False) -> None:
        obs = self.pending
        if obs is None:
            return
        held = self.inbox.get(obs.step - 1, {})
        if len(held) < obs.knowledge_expected and not force:
            return
        self.pending = None
        self.last_step = obs.step
        for step in [s for s in self.inbox if s < obs.step]:
            del self.inbox[step]
        command, outbox, states = self.brain.step(obs, list(held.values()))
        for message in outbox:
            publisher = self.pub_query if message.__class__.__name__ == "KnowledgeQuery" else self.pub_response
            publisher.publish(convert.knowledge_to_ros(message))
        for state in states:
            self.pub_state.publish(convert.state_to_ros(state))
        if states:
            self.publish_tree()
        self.pub_command.publish(convert.command_to_ros(command))

    def publish_tree(self) -> None:
        text = self.brain.tree_text()
        if text != self.tree_text:
            self.tree_text = text
            self.pub_tree.publish(String(data=text))

    def destroy_node(self) -> None:
        self.brain.close()
        super().destroy_node()
