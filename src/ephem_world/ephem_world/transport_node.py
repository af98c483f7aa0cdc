"""How the world node sends observations and takes commands (docs/lockstep.md, "Transports").

- :class:`BatchTransport` (the default): one ``ObservationBatch`` per step on
  ``/world/observations``, read by every agents process, and one
  ``CommandBatch`` per agents process and step back on ``/world/commands``.
  An agents process says hello (a ``CommandBatch`` stamped ``READY``)
  until step 0, once its host reads every robot's knowledge writers; the
  hello says how many readers each of its robots' knowledge writers has
  matched. The world starts when every robot has been announced, its
  writers reach every announcing process's host and the recorders, and
  every announcing process reads the observations.
- :class:`PerRobotTransport`: ``/robot_<i>/observation`` and
  ``/robot_<i>/command`` for every robot, two messages per robot and step;
  the world starts when every one of them is matched (a robot reads its
  observation once its process is connected) and the knowledge topics have
  a host's reader and the recorders' (graph introspection, which needs
  simple discovery or a super client).

Both hand the commands that arrive together to ``on_commands([(robot index, Command), ...])``,
sign what they publish with the trial key and check what they read before
deserialising it (``ephem_core.ros.auth``); a refused message goes to
``refuse(reason)``.
"""

from __future__ import annotations

from array import array
from collections.abc import Callable

from rclpy.node import Node

from ephem_core import topics
from ephem_core.batch import ObservationBatch
from ephem_core.messages import Command
from ephem_core.ros import auth, batch_convert, convert, qos, timeline
from ephem_interfaces import msg as ros

__all__ = ["BatchTransport", "PerRobotTransport", "make_transport"]

OnCommands = Callable[[list[tuple[int, Command]]], None]
Refuse = Callable[[str], None]


class BatchTransport:
    def __init__(self, node: Node, names: list[str], on_commands: OnCommands, recorders: int,
                 key: bytes | None = None, refuse: Refuse = lambda reason: None):
        self.node = node
        self.n = len(names)
        self.recorders = recorders
        self.on_commands = on_commands
        self.pub = auth.SignedPublisher(node.create_publisher(ros.ObservationBatch, topics.OBSERVATIONS, qos.BATCH),
                                        key)
        auth.checked_subscription(node, ros.CommandBatch, topics.COMMANDS, self.on_batch, qos.BATCH, key, refuse)
        self.announced: dict[int, int] = {}  # robot -> readers its knowledge writers matched (its last hello)
        self.hosts: set[str] = set()
        self.complaints: set[str] = set()

    def on_batch(self, message: ros.CommandBatch) -> None:
        timeline.mark("world.commands")
        batch = batch_convert.command_batch_from_ros(message)
        problem = batch.check()
        if problem:
            self.complain(problem)
            return
        robots = batch.robots
        if any(not 0 <= index < self.n for index in robots):
            self.complain(f"command batch from {batch.host or '?'}: robot index out of range")
            return
        if batch.is_hello:
            self.announced.update(zip(robots, batch.knowledge_sent, strict=True))
            self.hosts.add(batch.host)
            return
        self.on_commands(list(zip(robots, batch.commands(), strict=True)))

    def complain(self, what: str) -> None:
        if what not in self.complaints:  # once each: a flood must not flood the log
            self.complaints.add(what)
            self.node.get_logger().warning(f"{what}; ignored")

    def readers_needed(self) -> int:
        return len(self.hosts) + self.recorders

    def ready(self) -> bool:
        return (len(self.announced) == self.n and self.pub.get_subscription_count() >= len(self.hosts)
                and min(self.announced.values()) >= self.readers_needed())

    def waiting_for(self) -> str:
        """What :meth:`ready` still lacks, for the start-up timeout's error."""
        short = sum(1 for readers in self.announced.values() if readers < self.readers_needed())
        return (f"{len(self.announced)} of {self.n} robots announced by {len(self.hosts)} agents process(es), "
                f"{short} of them with fewer than {self.readers_needed()} knowledge readers; "
                f"{self.pub.get_subscription_count()} reader(s) of the observations")

    def publish(self, batch: ObservationBatch) -> None:
        timeline.mark("world.observations")
        self.pub.publish(batch_convert.observation_batch_to_ros(batch))
        timeline.mark("world.observed")


class PerRobotTransport:
    def __init__(self, node: Node, names: list[str], on_commands: OnCommands, recorders: int,
                 key: bytes | None = None, refuse: Refuse = lambda reason: None):
        self.node = node
        self.listeners = 1 + recorders  # a host's reader, and the recorders
        self.pubs = [auth.SignedPublisher(node.create_publisher(ros.Observation, topics.observation(name), qos.STEP),
                                          key) for name in names]
        self.subs = [auth.checked_subscription(node, ros.Command, topics.command(name), self._callback(i, on_commands),
                                               qos.STEP, key, refuse) for i, name in enumerate(names)]

    @staticmethod
    def _callback(index: int, on_commands: OnCommands) -> Callable[[ros.Command], None]:
        def callback(message: ros.Command) -> None:
            on_commands([(index, convert.command_from_ros(message))])

        return callback

    def ready(self) -> bool:
        for pub, sub in zip(self.pubs, self.subs, strict=True):
            if pub.get_subscription_count() < 1 or sub.get_publisher_count() < 1:
                return False
        return (self.node.count_subscribers(topics.QUERY) >= self.listeners
                and self.node.count_subscribers(topics.RESPONSE) >= self.listeners)

    def waiting_for(self) -> str:
        matched = sum(1 for pub, sub in zip(self.pubs, self.subs, strict=True)
                      if pub.get_subscription_count() >= 1 and sub.get_publisher_count() >= 1)
        return (f"{matched} of {len(self.pubs)} robots' observation and command topics matched; "
                f"{self.node.count_subscribers(topics.QUERY)} and {self.node.count_subscribers(topics.RESPONSE)} "
                f"of at least {self.listeners} readers on the knowledge query and response topics")

    def publish(self, batch: ObservationBatch) -> None:
        sent = array("I", batch.knowledge_sent)  # one copy for all robots' messages
        for publisher, observation in zip(self.pubs, batch.observations(), strict=True):
            observation.knowledge_sent = []  # the message takes the one array instead of converting a list
            message = convert.observation_to_ros(observation)
            message.knowledge_sent = sent
            publisher.publish(message)


def make_transport(kind: str, node: Node, names: list[str], on_commands: OnCommands, recorders: int,
                   key: bytes | None = None, refuse: Refuse = lambda reason: None) -> BatchTransport | PerRobotTransport:
    """``recorders``: how many recorder nodes every robot's knowledge writers must reach before step 0."""
    return (PerRobotTransport if kind == "per-robot" else BatchTransport)(node, names, on_commands, recorders, key,
                                                                          refuse)
