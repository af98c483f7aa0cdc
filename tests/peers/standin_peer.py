"""A passive stand-in: reads every topic a recorder reads, records nothing (issue 15, item 5).

    standin_peer.py --robots N [--name NODE]

Before the fix, any reader of the recorded topics satisfied
``--wait-for-recorder``: world and agents ran a whole trial with only this
node listening. Prints ``standin ready`` once subscribed; runs until SIGINT.
"""

from __future__ import annotations

import argparse
import signal
import sys

import rclpy
from rclpy.experimental import EventsExecutor
from rosgraph_msgs.msg import Clock

from ephem_core import topics
from ephem_core.ros import qos
from ephem_interfaces import msg as ros


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", type=int, required=True)
    parser.add_argument("--name", default="standin")
    args = parser.parse_args()
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    node = rclpy.create_node(args.name)
    heard = {"n": 0}

    def count(_message) -> None:
        heard["n"] += 1

    node.create_subscription(Clock, topics.CLOCK, count, qos.RECORDED)
    node.create_subscription(ros.WorldEvent, topics.EVENTS, count, qos.RECORDED)
    node.create_subscription(ros.WorldState, topics.STATE, count, qos.RECORDED)
    node.create_subscription(ros.KnowledgeQuery, topics.QUERY, count, qos.KNOWLEDGE)
    node.create_subscription(ros.KnowledgeResponse, topics.RESPONSE, count, qos.KNOWLEDGE)
    node.create_subscription(ros.KnowledgeState, topics.STATES, count, qos.KNOWLEDGE)
    print("standin ready", file=sys.stderr, flush=True)
    executor = EventsExecutor()
    executor.add_node(node)
    while not stop["now"]:
        executor.spin_once(timeout_sec=0.1)
    print(f"standin heard {heard['n']} messages", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
