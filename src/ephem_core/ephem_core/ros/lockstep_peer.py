"""The peer's half of ``world --lockstep-peer NODE`` (docs/lockstep.md, "Lockstep peers").

A node that must see every step of a trial (a monitor, a fault injector, a
viewer) runs this beside its own work::

    peer = LockstepPeer(node, dt=spec.world.dt, on_step=work, ready=my_publishers_matched)
    def work(step):      # called once per /clock step, in order
        ...              # read, publish, whatever the step needs
        peer.ack(step)   # now, or later from any callback: the world waits for it

``ready`` (optional) is polled until it holds before the ``/clock``
subscription is created, so the world, which waits for that subscription,
never starts a trial whose step 0 the peer's own messages would miss (e.g.
until the peer's publishers are matched by the readers they must reach).
:meth:`ack` publishes the ``PeerAck``. What the peer published before it
reaches its readers before the world's next step: rmw_fastrtps publishes
synchronously (sent in ``publish``, in order), so those messages are on
their way before the acknowledgement, which then takes two more hops
(peer to world, world to robots). Only a lost and resent packet could
still arrive later; waiting for the readers' acknowledgement
(``Publisher.wait_for_all_acked``) would exclude that too, but costs up to
the writer's heartbeat period (3 s by default in Fast DDS) per call.
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.clock import Clock as RosClock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from ephem_core import topics
from ephem_core.ros import qos
from ephem_interfaces import msg as ros


class LockstepPeer:
    def __init__(self, node: Node, dt: float, on_step: Callable[[int], None],
                 ready: Callable[[], bool] = lambda: True, iterations: int | None = None):
        self.node = node
        self.dt_ns = max(1, int(round(dt * 1e9)))
        self.on_step = on_step
        self.is_ready = ready
        self.iterations = iterations
        self.step = -1  # the last /clock step taken
        self.acked = -1  # the last step acknowledged
        self.listening = False
        self.pub_ack = node.create_publisher(ros.PeerAck, topics.PEER_ACK, qos.STEP)
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        self.ready_timer = node.create_timer(0.02, self.on_ready_check, clock=steady)

    def on_ready_check(self) -> None:
        if self.pub_ack.get_subscription_count() >= 1 and self.is_ready():
            self.node.destroy_timer(self.ready_timer)
            self.listening = True
            self.node.create_subscription(Clock, topics.CLOCK, self.on_clock, qos.RECORDED)

    def on_clock(self, message: Clock) -> None:
        step = (message.clock.sec * 1_000_000_000 + message.clock.nanosec) // self.dt_ns
        # Lockstep steps come in order, each once; anything else on /clock is not the world's step
        # (give ``iterations`` to also ignore a stamp past the trial, e.g. a forged one).
        if step <= self.step or (self.iterations is not None and step >= self.iterations):
            return
        self.step = step
        self.on_step(step)

    def ack(self, step: int) -> None:
        """Tell the world this peer is done with ``step``."""
        self.acked = max(self.acked, step)
        self.pub_ack.publish(ros.PeerAck(node=self.node.get_name(), step=step))
