"""The batch transport's end in an agents process: one node that talks to the world for all its robots.

Each step it takes the one ``ObservationBatch`` on ``/world/observations``,
hands every robot of this process its own observation (the robots are
still their own nodes: each waits for its step's knowledge messages on its
own subscriptions and publishes its knowledge, state and tree on its own
publishers), collects their commands and sends them to the world as one
``CommandBatch`` on ``/world/commands``. Before step 0 it repeats a hello
(``READY``) naming its robots, once every one of them is connected
(docs/lockstep.md, "Transports").
"""

from __future__ import annotations

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from ephem_core import topics, validation
from ephem_core.batch import CommandBatch
from ephem_core.messages import Command
from ephem_core.ros import auth, batch_convert, graph, qos, timeline
from ephem_interfaces import msg as ros

__all__ = ["AgentsHost", "host_name"]

HELLO_PERIOD = 0.1  # s
BARRIER_CHECK_PERIOD = 0.05  # s
WAITING_REPORT_PERIOD = 30.0  # s


def host_name(indices: list[int]) -> str:
    return f"agents_{indices[0]}_{indices[-1]}"


class AgentsHost(Node):
    def __init__(self, indices: list[int], n_robots: int, key: bytes | None = None):
        super().__init__(host_name(indices), start_parameter_services=False,
                         parameter_overrides=[graph.NO_TYPE_DESCRIPTION_SERVICE])
        self.indices = list(indices)
        self.n_robots = n_robots
        self.robots: list = []  # AgentNode, in the order of indices; set by attach()
        self.started = False
        self.step = -1
        self.commands: dict[int, Command] = {}
        # Signed with the trial key, and the world's batches checked before they are deserialised.
        self.pub = auth.SignedPublisher(self.create_publisher(ros.CommandBatch, topics.COMMANDS, qos.BATCH), key)
        self.sub = auth.checked_subscription(self, ros.ObservationBatch, topics.OBSERVATIONS, self.on_batch,
                                             qos.BATCH, key, self.refuse)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.hello_timer = self.create_timer(HELLO_PERIOD, self.on_hello_timer, clock=steady)
        # One barrier timer for all robots of the process, not one each: 50
        # timers at 20 Hz would wake the process a thousand times a second.
        self.create_timer(BARRIER_CHECK_PERIOD, self.on_barrier_timer, clock=steady)
        self.rejected = 0
        # A start-up that does not connect says what it waits for (a lost discovery shows which
        # endpoints are short), every WAITING_REPORT_PERIOD seconds until step 0.
        self.waiting_timer = self.create_timer(WAITING_REPORT_PERIOD, self.on_waiting_timer, clock=steady)

    def attach(self, robots: list) -> None:
        self.robots = list(robots)

    def send_command(self, index: int, command: Command) -> None:
        """A robot's command; the batch goes out once every robot of this process has given its own."""
        if command.step != self.step:
            return  # for a step the world has left
        self.commands[index] = command
        if len(self.commands) == len(self.robots):
            robots = self.indices
            timeline.mark("agents.commands")
            self.pub.publish(batch_convert.command_batch_to_ros(
                CommandBatch.of(self.step, self.get_name(), robots, [self.commands[i] for i in robots])))
            timeline.mark("agents.commanded")
            self.commands = {}

    def connected(self) -> bool:
        """Every robot is ready, and this process's reader has matched the world's observations.

        The world checks its own end (a reader per announcing process);
        this is the other: a batch that reached a reader not yet matched to
        its writer would be lost.
        """
        return bool(self.robots) and all(robot.ready for robot in self.robots) and self.sub.get_publisher_count() >= 1

    def on_hello_timer(self) -> None:
        if self.started:
            self.destroy_timer(self.hello_timer)
        elif self.connected():
            self.pub.publish(batch_convert.command_batch_to_ros(CommandBatch.hello(self.get_name(), self.indices)))

    def waiting_report(self) -> str:
        """What this process still waits for before its hello ("" when nothing)."""
        short = [(robot.get_name(), robot.waiting_for()) for robot in self.robots if not robot.ready]
        parts = []
        if short:
            listed = "; ".join(f"{name}: {what}" for name, what in short[:3])
            parts.append(f"{len(short)} of {len(self.robots)} robots not connected ({listed}"
                         f"{'; ...' if len(short) > 3 else ''})")
        if self.sub.get_publisher_count() < 1:
            parts.append("the world's observations not matched")
        return "; ".join(parts)

    def on_waiting_timer(self) -> None:
        if self.started:
            self.destroy_timer(self.waiting_timer)
            return
        report = self.waiting_report() or "every robot connected, hello sent; no observation batch from the world yet"
        self.get_logger().warning(f"still waiting to start: {report}")

    def on_barrier_timer(self) -> None:
        if self.started:  # every robot: a waiting one's barrier, and anyone's copies (ephem_agent.resend)
            for robot in self.robots:
                robot.on_barrier_timer()

    def refuse(self, reason: str) -> None:
        """A batch refused before it was read (a bad code): every robot of the process counts it."""
        self.rejected += 1
        for robot in self.robots:
            robot.brain.refuse(reason)

    def on_batch(self, message: ros.ObservationBatch) -> None:
        timeline.mark("agents.observations")
        if not self.robots or not all(robot.ready for robot in self.robots):
            return  # not connected yet (a restarted process): as if not subscribed
        batch = batch_convert.observation_batch_from_ros(message)
        problem = batch.check(self.n_robots)
        if problem:
            self.rejected += 1
            if self.rejected == 1:
                self.get_logger().warning(f"observation batch for step {batch.step}: {problem}; ignored")
            return
        if batch.step <= self.step:
            return  # a repeat
        window = validation.observation_window(batch.step, self.step, -1)
        if window:  # a step far ahead would make every later genuine batch look like a repeat
            self.rejected += 1
            for robot in self.robots:
                robot.brain.refuse(f"transport: {window}")
            return
        self.started = True
        self.step = batch.step
        self.commands = {}
        observations = batch.observations(self.indices)
        # One check for the whole batch; only if it finds something does each robot check (and refuse) its own.
        checked = validation.observations_clean(observations, self.n_robots)
        for robot, observation in zip(self.robots, observations):
            robot.observe(observation, checked)
