"""Lockstep peers: extra nodes the world waits for at every step (``world --lockstep-peer NODE``).

A researcher's node that must see every step of a trial (a slow monitor, a
fault injector, a viewer that may miss nothing) names itself to the world
with ``--lockstep-peer``. The world then (docs/lockstep.md, "Lockstep peers"):

- starts step 0 only once every peer's ``/clock`` subscription and its
  ``world/peer_ack`` publisher are matched (so the peer hears step 0);
- applies the commands of step k only once every peer has published a
  ``PeerAck`` of its name for step k, under the same ``--command-timeout``
  as the robots;
- declares a peer that misses its deadline missing, no longer waits for it
  until it acknowledges a current step again (it rejoins, like a robot), and
  announces it in the end of the trial (``ephem_core.integrity``), which
  marks the trial perturbed with the peer's name.

Without peers the world creates none of this: nothing changes for a trial
that does not use it, and its steps cost nothing more.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from rclpy.node import Node
from rclpy.publisher import Publisher

from ephem_core import topics
from ephem_core.ros import graph, qos
from ephem_interfaces import msg as ros

class LockstepPeers:
    """The world's side of its lockstep peers: readiness, one acknowledgement per peer and step, timeouts."""

    def __init__(self, node: Node, names: Sequence[str], on_complete: Callable[[], None]):
        self.node = node
        self.names = list(names)
        self.index = {name: i for i, name in enumerate(self.names)}
        self.on_complete = on_complete  # called when the last awaited acknowledgement of the step arrived
        self.step = -1
        self.acked = [False] * len(self.names)
        self.missing = [False] * len(self.names)
        self.waiting = 0
        self.first_missing: dict[str, int] = {}  # peer -> first step it missed
        self.timeouts = 0
        self.ignored = 0  # acknowledgements of no peer, or of another step
        self.sub = node.create_subscription(ros.PeerAck, topics.PEER_ACK, self.on_ack, qos.STEP)

    def ready(self, clock_publisher: Publisher) -> bool:
        """Every peer reads ``/clock`` and publishes acknowledgements, and both ends are matched.

        The world's ``/clock`` writer must have matched every ``/clock``
        reader the graph shows, the peers' included, or step 0's ``/clock``
        could miss a peer whose reader is known but not yet matched.
        """
        if self.sub.get_publisher_count() < len(self.names):
            return False
        if not all(graph.subscribed(self.node, [topics.CLOCK], name) for name in self.names):
            return False
        acking = graph.publisher_nodes(self.node, topics.PEER_ACK)
        if graph.names_known() and not all(name in acking for name in self.names):
            return False
        return clock_publisher.get_subscription_count() >= len(graph.subscriber_nodes(self.node, topics.CLOCK))

    def unready(self) -> list[str]:
        """The peers not (yet) seen reading ``/clock``: for the start-up timeout's message."""
        return [name for name in self.names if not graph.subscribed(self.node, [topics.CLOCK], name)]

    def begin(self, step: int) -> None:
        self.step = step
        self.acked = [False] * len(self.names)
        self.waiting = sum(1 for m in self.missing if not m)

    def on_ack(self, message: ros.PeerAck) -> None:
        i = self.index.get(message.node)
        if i is None or message.step != self.step or self.acked[i]:
            self.ignored += 1  # no peer of ours, late, early or repeated
            return
        self.acked[i] = True
        if self.missing[i]:
            self.missing[i] = False
            self.node.get_logger().info(f"lockstep peer {message.node} rejoined at step {self.step}")
            return
        self.waiting -= 1
        if self.waiting == 0:
            self.on_complete()

    def end(self, step: int) -> None:
        """The step ends: a peer that has not acknowledged it is missing from now on."""
        for i, name in enumerate(self.names):
            if not self.acked[i] and not self.missing[i]:
                self.missing[i] = True
                self.timeouts += 1
                self.first_missing.setdefault(name, step)
                self.node.get_logger().warning(f"lockstep peer {name} did not acknowledge step {step}; "
                                               "no longer waited for")
        self.waiting = 0
