"""A hostile peer: floods ``/world/observations`` at full rate (issue 27, item 5).

    observation_flood.py --kind junk|replay|both [--duration 30] [--start-after-batches 1]

It subscribes to ``/world/observations`` (raw bytes) and, once it has heard
``--start-after-batches`` genuine batches (the trial is running), publishes
as fast as one Python process can for ``--duration`` seconds:

* ``junk``: a well-formed ``ObservationBatch`` without a trial key (its code
  all zeros), stamped far ahead (``JUNK_STEP``, so only its code refuses
  it): what a keyless node on the domain would send;
* ``replay``: the newest genuine batches heard, their bytes unchanged (valid
  codes), round robin over the last ``REPLAYED``: a replay flood;
* ``both``: the two, alternating.

Its writer is reliable (a best-effort one would match no reader of the
topic) and keeps the last 4096 samples: it never waits for a slow reader.
With ``--hosts N`` it prints ``flood matched`` once its reader has matched the
world's writer and its writer N readers (the hosts'), besides its own: a test
starts the trial's recorder, and so step 0, only then (the world waits for it),
so the flood overlaps the trial however slow discovery is.
It prints ``flood started``/``flood stopped`` on stderr and, at the end,
``RESULT {"sent": {kind: n}, "seconds": s, "rate": r, "heard": n}`` on stdout.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from collections import deque

import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.serialization import serialize_message

from ephem_core.ros import qos
from ephem_interfaces.msg import ObservationBatch

TOPIC = "/world/observations"
REPLAYED = 8  # genuine batches kept for the replay
JUNK_STEP = 2**31
BURST = 500  # messages between two looks at the wire (to hear the newest genuine batch)


class ObservationFlood:
    def __init__(self, node, kind: str, robots: int):
        self.kind = kind
        self.robots = robots
        self.heard: deque[bytes] = deque(maxlen=REPLAYED)
        self.heard_count = 0
        self.sent = {"junk": 0, "replay": 0}
        self.pub = node.create_publisher(ObservationBatch, TOPIC, qos.reliable(4096))
        self.sub = node.create_subscription(ObservationBatch, TOPIC, self.on_batch, qos.BATCH, raw=True)
        self.turn = 0
        self.junk_bytes = self.junk()

    def on_batch(self, data: bytes) -> None:
        if data == self.junk_bytes or data in self.heard:
            return  # one of our replays, or a repeat
        self.heard.append(data)
        self.heard_count += 1

    def junk(self) -> bytes:
        batch = ObservationBatch(step=JUNK_STEP, knowledge_expected=0)
        batch.knowledge_sent = [0] * self.robots
        batch.pose = [1.0, 1.0, 0.0] * self.robots
        batch.carrying = [-1] * self.robots
        batch.carrying_colour = [255] * self.robots
        batch.target_offsets = [0] * (self.robots + 1)
        batch.robot_offsets = [0] * (self.robots + 1)
        return serialize_message(batch)

    def burst(self) -> None:
        junk = self.junk_bytes
        for _ in range(BURST):
            self.turn += 1
            use_junk = self.kind == "junk" or (self.kind == "both" and self.turn % 2 == 0)
            if use_junk or not self.heard:
                self.pub.publish(junk)
                self.sent["junk"] += 1
            else:
                self.pub.publish(self.heard[self.turn % len(self.heard)])
                self.sent["replay"] += 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kind", choices=("junk", "replay", "both"), default="both")
    parser.add_argument("--robots", type=int, default=10, help="robots in the junk batches")
    parser.add_argument("--duration", type=float, default=30.0, help="seconds of flood (until SIGINT or this)")
    parser.add_argument("--start-after-batches", type=int, default=1,
                        help="genuine batches heard before the flood starts")
    parser.add_argument("--give-up", type=float, default=300.0, help="seconds to wait for the trial")
    parser.add_argument("--hosts", type=int, default=0, help="say 'flood matched' once this many hosts' readers are")
    args = parser.parse_args()
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    node = rclpy.create_node("observation_flood")
    flood = ObservationFlood(node, args.kind, args.robots)
    executor = EventsExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + args.give_up
    matched = args.hosts == 0
    while not stop["now"] and flood.heard_count < args.start_after_batches and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        # Its own writer and reader match each other: one more on each side than the trial's.
        if not matched and flood.sub.get_publisher_count() >= 2 and flood.pub.get_subscription_count() >= 1 + args.hosts:
            matched = True
            print("flood matched", file=sys.stderr, flush=True)
    started = time.monotonic()
    print("flood started", file=sys.stderr, flush=True)
    while not stop["now"] and time.monotonic() - started < args.duration and flood.heard_count:
        executor.spin_once(timeout_sec=0)
        flood.burst()
    seconds = time.monotonic() - started
    print("flood stopped", file=sys.stderr, flush=True)
    total = sum(flood.sent.values())
    print("RESULT " + json.dumps({"sent": flood.sent, "seconds": round(seconds, 2),
                                  "rate": round(total / seconds, 1) if seconds > 0 else 0.0,
                                  "heard": flood.heard_count}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
