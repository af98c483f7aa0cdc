"""A hostile peer: floods /knowledge/query and /knowledge/response with bad and spoofed messages.

    rogue_peer.py --robots N [--mode flood|race] [--rate MSGS_PER_S] [--big-every S]
                  [--duration S]

It waits for the trial's first ``/clock`` (so it never counts as one of the
readers the robots wait for before step 0), then attacks until SIGINT,
SIGTERM or ``--duration`` and prints ``RESULT {"sent": {category: count},
...}`` on stdout.

``flood`` (the default) sends, round robin, at ``--rate`` messages/s:

* ``foreign_sender``: responses and queries from names that are no robot
  of the trial (``rogue_7``, ``""``, a 10 kB name);
* ``malformed`` / ``nested`` / ``unknown_behaviour`` / ``unsolicited``:
  responses claiming a real robot's name, with malformed strings, a
  4000-character nesting (past the codec's depth bound), behaviour names
  outside the whitelist (``exec``, ``import``), and query ids nobody asked;
  stamped with the step the robots are collecting (the last ``/clock`` - 1)
  and seq numbers both in range (1..3) and out of range (0, 4N + 1, 2^32-1);
* ``not_announced``: a real robot's name, the collected step, and the first
  seq number past what the world announced for it (read from
  ``/robot_0/observation``'s ``knowledge_sent``);
* ``echo``: every genuine message heard, replayed at once with the same
  (sender, step, seq) and a poisoned content;
* ``window``: stamps far in the past and the future;
* ``oversized``: every ``--big-every`` seconds a 1 MB subtree string.

All of these arrive after the genuine message of the same (sender, step,
seq) would (the step being collected was announced only after every robot
had published it), so a correct robot refuses every one of them.

``race`` is the perfectly timed spoof the protocol cannot refuse: for
every genuine query heard, it answers at once, as another robot and with
seq 1 of the next step, before the real responder has even ticked; the
subtree cycles through malformed, another colour's valid tree, too deep
and unknown behaviour. Plus a response to a query id nobody asked.
"""

from __future__ import annotations

import argparse
import itertools
import json
import signal
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock

from ephem_agent import ros_qos as qos
from ephem_interfaces.msg import KnowledgeQuery, KnowledgeResponse, Observation

LETTERS = "RGYB"


def valid_subtree(colour: int) -> str:
    c = LETTERS[colour % 4]
    return (f"ephem/1 seq(sense(colour={c}),sel(deliver(colour={c},radius=0.75,x=1.5,y=1.5),"
            f"fetch(colour={c},reach=0.25)))")


MALFORMED = [
    "",
    "ephem/1",
    "ephem/2 seq(sense(colour=R))",
    "ephem/1 seq(sense(colour=R),sel(deliver(colour=R,radius=0.75,x=1.5",  # truncated
    "ephem/1 seq(sense(colour=Q),fetch(colour=R,reach=0.25))",
    "ephem/1 seq(sense(colour=R),fetch(colour=R,reach=nan))",
    "ephem/1 seq(sense(colour=R),fetch(colour=R,reach=1e999))",
    "ephem/1 __import__('os').system('true')",
    "\x00\xff\ufffd ephem/1 seq()",
    "ephem/1 seq(sense(colour=R),fetch(colour=R,reach=0.25)) trailing",
]
NESTED = "ephem/1 " + "seq(" * 990 + "sense(colour=R)" + ")" * 990  # < 4096 chars, depth 991
UNKNOWN = [
    "ephem/1 seq(sense(colour=R),exec(cmd=1))",
    "ephem/1 seq(sense(colour=R),import(name=os))",
    "ephem/1 seq(sense(colour=R),walk(speed=9))",  # robot-level behaviours are not shareable
]
BIG = "ephem/1 seq(" + "x" * (1 << 20) + ")"


class Rogue:
    def __init__(self, node, robots: int, mode: str, rate: float, big_every: float):
        self.node = node
        self.robots = robots
        self.names = [f"robot_{i}" for i in range(robots)]
        self.mode = mode
        self.rate = rate
        self.big_every = big_every
        self.step = -1  # last /clock step
        self.announced: list[int] = []  # knowledge_sent of the last observation of robot_0
        self.sent: dict[str, int] = {}
        self.heard = 0
        self.pub_q = node.create_publisher(KnowledgeQuery, "/knowledge/query", qos.KNOWLEDGE)
        self.pub_r = node.create_publisher(KnowledgeResponse, "/knowledge/response", qos.KNOWLEDGE)
        node.create_subscription(Clock, "/clock", self.on_clock, qos.RECORDED)
        self.listening = False
        self.next_big = 0.0
        self.cycle = itertools.cycle(self.generators())
        self.counter = itertools.count(1)
        self.race_payloads = itertools.cycle(["malformed", "other_colour", "nested", "unknown"])

    # ------------------------------------------------------------ listening

    def on_clock(self, message: Clock) -> None:
        ns = message.clock.sec * 1_000_000_000 + message.clock.nanosec
        self.step = max(self.step, round(ns / 10_000_000))
        if not self.listening:
            # Subscribe only now: before step 0 the robots count the readers of
            # their topics, and a rogue must not stand in for the recorder.
            self.listening = True
            self.node.create_subscription(KnowledgeQuery, "/knowledge/query", self.on_query, qos.KNOWLEDGE)
            self.node.create_subscription(KnowledgeResponse, "/knowledge/response", self.on_response, qos.KNOWLEDGE)
            self.node.create_subscription(Observation, "/robot_0/observation", self.on_observation, qos.STEP)
            print("rogue attacking", file=sys.stderr, flush=True)

    def on_observation(self, message: Observation) -> None:
        self.announced = list(message.knowledge_sent)

    def genuine(self, name: str) -> bool:
        return name in self.names

    def on_query(self, message: KnowledgeQuery) -> None:
        if not self.genuine(message.asker) or message.x == -1234.5:
            return  # our own
        self.heard += 1
        if self.mode == "race":
            self.race_answer(message)
        else:  # echo: same (sender, step, seq), poisoned content
            echo = KnowledgeQuery(step=message.step, seq=message.seq, query_id=message.query_id + 7,
                                  asker=message.asker, x=-1234.5, y=0.0, colour=(message.colour + 1) % 4)
            self.publish("echo", echo)

    def on_response(self, message: KnowledgeResponse) -> None:
        if not self.genuine(message.responder) or message.x == -1234.5:
            return
        self.heard += 1
        if self.mode != "race":
            echo = KnowledgeResponse(step=message.step, seq=message.seq, query_id=message.query_id,
                                     responder=message.responder, asker=message.asker, x=-1234.5, y=0.0,
                                     colour=message.colour, subtree=MALFORMED[3])
            self.publish("echo", echo)

    # ------------------------------------------------------------ sending

    def publish(self, category: str, message) -> None:
        (self.pub_q if isinstance(message, KnowledgeQuery) else self.pub_r).publish(message)
        self.sent[category] = self.sent.get(category, 0) + 1

    def response(self, step: int, seq: int, responder: str, subtree: str, asker: str = "robot_0",
                 colour: int = 0, query_id: int | None = None) -> KnowledgeResponse:
        return KnowledgeResponse(step=max(0, step) & 0xFFFFFFFF, seq=seq & 0xFFFFFFFF,
                                 query_id=(next(self.counter) + 100_000 if query_id is None else query_id),
                                 responder=responder, asker=asker, x=-1234.5, y=0.0, colour=colour % 256,
                                 subtree=subtree)

    def seqs(self) -> list[int]:
        return [1, 2, 3, 0, 4 * self.robots + 1, 0xFFFFFFFF]

    def generators(self):
        """Round robin of attack makers; each returns (category, message)."""
        n = self.robots

        def name(k: int) -> str:
            return self.names[k % n]

        seqs = self.seqs()
        k = itertools.count()

        def foreign():
            i = next(k)
            sender = ["rogue_7", "", "robot_" + "9" * 40, "x" * 10_000][i % 4]
            if i % 2:
                return "foreign_sender", KnowledgeQuery(step=max(0, self.step - 1), seq=1, query_id=i,
                                                        asker=sender, x=-1234.5, y=0.0, colour=i % 4)
            return "foreign_sender", self.response(self.step - 1, 1, sender, valid_subtree(i), name(i), i % 4)

        def malformed():
            i = next(k)
            return "malformed", self.response(self.step - 1, seqs[i % len(seqs)], name(i),
                                              MALFORMED[i % len(MALFORMED)], name(i + 1), i % 4)

        def nested():
            i = next(k)
            return "nested", self.response(self.step - 1, seqs[i % len(seqs)], name(i), NESTED, name(i + 1), 0)

        def unknown():
            i = next(k)
            return "unknown_behaviour", self.response(self.step - 1, seqs[i % len(seqs)], name(i),
                                                      UNKNOWN[i % len(UNKNOWN)], name(i + 1), 0)

        def unsolicited():
            i = next(k)
            return "unsolicited", self.response(self.step - 1, seqs[i % len(seqs)], name(i), valid_subtree(i),
                                                name(i + 1), i % 4, query_id=900_000 + i)

        def not_announced():
            i = next(k)
            robot = i % n
            sent = self.announced[robot] if robot < len(self.announced) else 0
            if i % 2:
                return "not_announced", KnowledgeQuery(step=max(0, self.step - 1), seq=sent + 1, query_id=77_000 + i,
                                                       asker=name(robot), x=-1234.5, y=0.0, colour=i % 4)
            return "not_announced", self.response(self.step - 1, sent + 1, name(robot), valid_subtree(i),
                                                  name(robot + 1), i % 4)

        def window():
            i = next(k)
            step = [self.step + 50, self.step - 50, 0xFFFFFFFF, self.step + 3][i % 4]
            return "window", self.response(step, 1, name(i), valid_subtree(i), name(i + 1), i % 4)

        return [foreign, malformed, nested, unknown, unsolicited, not_announced, window]

    def race_answer(self, query: KnowledgeQuery) -> None:
        """Answer as another robot, seq 1 of the next step: before the real responder can."""
        asker = self.names.index(query.asker)
        responder = self.names[(asker + 1) % self.robots] if self.robots > 1 else query.asker
        for other in reversed(self.names):  # prefer an M robot: the one that will really answer
            if other != query.asker:
                responder = other
                break
        payload = next(self.race_payloads)
        subtree = {
            "malformed": MALFORMED[3],
            "other_colour": valid_subtree(query.colour + 1),
            "nested": NESTED,
            "unknown": UNKNOWN[0],
        }[payload]
        self.publish(f"race_{payload}", self.response(query.step + 1, 1, responder, subtree, query.asker,
                                                      query.colour, query.query_id))
        self.publish("race_unsolicited", self.response(query.step + 1, 2, responder, valid_subtree(query.colour),
                                                       query.asker, query.colour, query.query_id + 5000))

    def tick(self, now: float) -> None:
        if self.step < 0 or self.mode != "flood":
            return
        category, message = next(self.cycle)()
        self.publish(category, message)
        if self.big_every > 0 and now >= self.next_big:
            self.next_big = now + self.big_every
            self.publish("oversized", self.response(self.step - 1, 1, self.names[0], BIG, self.names[-1], 0))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", type=int, required=True, help="robots in the trial (names to spoof)")
    parser.add_argument("--mode", choices=("flood", "race"), default="flood")
    parser.add_argument("--rate", type=float, default=2000.0, help="flood messages per second")
    parser.add_argument("--big-every", type=float, default=0.5, help="seconds between 1 MB strings (0: none)")
    parser.add_argument("--duration", type=float, default=600.0, help="seconds at most")
    args = parser.parse_args()
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    node = rclpy.create_node("rogue")
    rogue = Rogue(node, args.robots, args.mode, args.rate, args.big_every)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    start = time.monotonic()
    deadline = start + args.duration
    period = 1.0 / args.rate if args.rate > 0 else 1.0
    next_send = time.monotonic()
    attack_started = None
    while not stop["now"] and time.monotonic() < deadline:
        wait = 0.05 if rogue.step < 0 or args.mode == "race" else max(0.0, min(0.005, next_send - time.monotonic()))
        executor.spin_once(timeout_sec=wait)
        now = time.monotonic()
        if rogue.step >= 0 and attack_started is None:
            attack_started = now
        burst = 0
        while now >= next_send and burst < 200:  # catch up in bursts, bounded
            rogue.tick(now)
            next_send += period
            burst += 1
        if now - next_send > 1.0:
            next_send = now  # fell behind: do not try to catch up more than a second
    elapsed = time.monotonic() - (attack_started or time.monotonic())
    total = sum(rogue.sent.values())
    print("RESULT " + json.dumps({"sent": rogue.sent, "total": total, "seconds": round(elapsed, 2),
                                  "rate": round(total / elapsed, 1) if elapsed > 0 else 0.0,
                                  "heard": rogue.heard, "last_step": rogue.step}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
