"""A hostile peer: floods /knowledge/query and /knowledge/response with bad and spoofed messages.

    rogue_peer.py --robots N [--mode flood|race] [--per-step K] [--big-every-steps B]
                  [--rate MSGS_PER_S] [--big-every S] [--duration S]

It waits for the trial's first ``/clock`` (so it never counts as one of the
readers the robots wait for before step 0), then attacks until SIGINT,
SIGTERM or ``--duration`` and prints ``RESULT {"sent": {category: count},
...}`` on stdout.

``flood`` (the default) sends, round robin, ``--per-step`` messages for
every ``/clock`` step it hears from step 1 on (and a 1 MB string every
``--big-every-steps`` steps), so the flood's size is a function of the
trial's length, not of the machine's speed; or, with ``--per-step 0``, at
``--rate`` messages/s of wall-clock time (a 1 MB string every
``--big-every`` seconds), for benches:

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
* ``oversized``: a 1 MB subtree string (every ``--big-every-steps`` steps,
  or every ``--big-every`` seconds).

All of these arrive after the genuine message of the same (sender, step,
seq) would (the step being collected was announced only after every robot
had published it), so a correct robot refuses every one of them.

``forge`` (issue 15, items 6-9) forges the lockstep and the recorded
topics, once per ``/clock`` step k from step 1 on, round robin: an
observation for robot_1 with a 1-element ``robot_xy`` (step k) and one
stamped 2^32 - 1; a command for robot_2 of step k with ``knowledge_sent``
1000, published before robot_2 answers; knowledge responses claiming
robot_2 stamped k + 1 and k + 2 (slot pre-fill); a KnowledgeState of
robot_0 with ``grafted`` 2^32 - 1; a WorldEvent DELIVERY of an already
delivered target (100 of them once); and a ``/clock`` at 10^6 s.

``first`` (issue 15, items 6 and 8: what only the trial key refuses) sends,
at every ``/clock`` step k from step 1 on, well-formed messages that arrive
before the genuine ones and pass every check but the authentication code:
knowledge responses and queries claiming each robot, stamped k and k + 1
(the slots the robots fill next: before the key, the first one won its
slot and the genuine message was refused as a repeat); a ``CommandBatch``
for robot_8 of step k, as its agents process would send it, with
``knowledge_sent`` 4N (every robot then waited for messages nobody sent)
or 0 (the genuine messages of the step were then dropped as not
announced); an ``ObservationBatch`` for step k + 1 (the agents processes
took it, and the genuine one was a repeat); the same command on
``/robot_8/command`` and an observation for step k + 1 on
``/robot_1/observation`` (the per-robot transport's topics); a
``KnowledgeState`` of robot_0 one graft ahead; a ``WorldEvent`` PICKUP.

``race`` is the perfectly timed spoof the protocol cannot refuse (run the
responder in a process of its own, see test_hostile): for every genuine
query it hears, it answers at once as the last robot (the M robot of the
test configs, which answers every query), with the seq number that robot
will use in the next step, before that robot has ticked; the subtree cycles
through malformed, another colour's valid tree, too deep and unknown
behaviour. At every ``/clock`` k it also pre-places, for steps k+1..k+4,
seq 1 and 2 of that robot answering the last open query of an asker (seq 2
with a query id nobody asked). Whatever arrives first takes the (sender,
step, seq) slot, and the genuine message is refused as a repeat.
"""

from __future__ import annotations

import argparse
import itertools
import json
import signal
import sys
import time

import rclpy
from rclpy.experimental import EventsExecutor
from rosgraph_msgs.msg import Clock

from ephem_core.ros import qos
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
NESTED = "ephem/1 " + "seq(" * 700 + "sense(colour=R)" + ")" * 700  # < 4096 chars, depth 701
UNKNOWN = [
    "ephem/1 seq(sense(colour=R),exec(cmd=1))",
    "ephem/1 seq(sense(colour=R),import(name=os))",
    "ephem/1 seq(sense(colour=R),walk(speed=9))",  # robot-level behaviours are not shareable
]
BIG = "ephem/1 seq(" + "x" * (1 << 20) + ")"
RACE_AHEAD = 4  # steps ahead the race mode pre-places spoofs (the robots keep +-2 around their own)
RACE_SENDERS = 1  # the last robot (the M robot of the test configs, which does the answering)


class Rogue:
    def __init__(self, node, robots: int, mode: str, rate: float, big_every: float, per_step: int = 0,
                 big_every_steps: int = 0):
        self.node = node
        self.per_step = per_step
        self.big_every_steps = big_every_steps
        self.flooded = 0  # steps flooded (per-step mode)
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
        self.open_queries: dict[str, KnowledgeQuery] = {}  # race: last query of each asker, until answered
        self.queries_in: dict[int, int] = {}  # race: queries heard per step (the latest step only)
        self.raced = -1
        if mode == "forge":
            self.forge_setup()
        elif mode == "first":
            self.first_setup()

    # ------------------------------------------------------------ listening

    def on_clock(self, message: Clock) -> None:
        ns = message.clock.sec * 1_000_000_000 + message.clock.nanosec
        if message.clock.sec >= 1_000_000:
            return  # our own forged /clock
        step = round(ns / 10_000_000)
        fresh = step > self.step
        self.step = max(self.step, step)
        if self.mode == "race":
            self.race(self.step)
        elif fresh and self.mode == "forge":
            self.forge_step()
        elif fresh and self.mode == "first":
            self.first_step()
        elif fresh and self.per_step > 0:
            self.flood_step()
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
        elif self.mode != "first":  # echo: same (sender, step, seq), poisoned content
            echo = KnowledgeQuery(step=message.step, seq=message.seq, query_id=message.query_id + 7,
                                  asker=message.asker, x=-1234.5, y=0.0, colour=(message.colour + 1) % 4)
            self.publish("echo", echo)

    def on_response(self, message: KnowledgeResponse) -> None:
        if not self.genuine(message.responder) or message.x == -1234.5:
            return
        self.heard += 1
        query = self.open_queries.get(message.asker)
        if query is not None and query.query_id == message.query_id and message.subtree.startswith("ephem/1 seq(sense"):
            if message.x != query.x or message.y != query.y:  # a genuine answer (not one of ours) closed it
                del self.open_queries[message.asker]
        if self.mode not in ("race", "first"):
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
        """Answer at once as the robot that will answer, seq 1 of the next step; remember the query."""
        self.open_queries[query.asker] = query
        sender = self.names[-1]  # the M robot of the test configs: it answers every query
        if sender == query.asker:
            return
        # It answers the queries of a step in the order it heard them: the
        # k-th query of step s (as heard here) gets its seq k in step s + 1.
        seq = self.queries_in.get(query.step, 0) + 1
        self.queries_in = {query.step: seq}
        payload = next(self.race_payloads)
        self.publish(f"race_{payload}", self.spoof(query.step + 1, seq, sender, self.payload(payload, query.colour),
                                                   query, query.query_id))

    def spoof(self, step: int, seq: int, responder: str, subtree: str, query: KnowledgeQuery,
              query_id: int) -> KnowledgeResponse:
        """A response placed where the asker hears it (its own position: within communication range)."""
        return KnowledgeResponse(step=step, seq=seq, query_id=query_id, responder=responder, asker=query.asker,
                                 x=query.x, y=query.y, colour=query.colour, subtree=subtree)

    @staticmethod
    def payload(kind: str, colour: int) -> str:
        return {
            "malformed": MALFORMED[3],
            "other_colour": valid_subtree(colour + 1),
            "nested": NESTED,
            "unknown": UNKNOWN[0],
        }[kind]

    def race(self, step: int) -> None:
        """Pre-place, for step + 2 (inside the robots' step window), seq 1 and 2 of every robot.

        A robot's genuine first message of that step then arrives second and
        is refused as a repeat; if the robot really sends one, the world
        announces it and the spoof takes its place in the step's inbox.
        """
        for target in range(step + 1, step + 1 + RACE_AHEAD):
            if target > self.raced:
                self.raced = target
                self.race_step(target)

    def race_step(self, target: int) -> None:
        for sender in self.names[-RACE_SENDERS:]:
            asked = [q for a, q in sorted(self.open_queries.items()) if a != sender]
            if not asked:
                continue
            query = asked[target % len(asked)]
            payload = next(self.race_payloads)
            self.publish(f"race_{payload}", self.spoof(target, 1, sender, self.payload(payload, query.colour),
                                                       query, query.query_id))
            self.publish("race_unsolicited", self.spoof(target, 2, sender, valid_subtree(query.colour), query,
                                                        query.query_id + 5000))

    def forge_setup(self) -> None:
        from ephem_interfaces.msg import Command, KnowledgeState, WorldEvent

        self.forge_types = (Command, KnowledgeState, WorldEvent)
        self.pub_obs = self.node.create_publisher(Observation, "/robot_1/observation", qos.STEP)
        self.pub_cmd = self.node.create_publisher(Command, "/robot_2/command", qos.STEP)
        self.pub_state = self.node.create_publisher(KnowledgeState, "/robot_0/knowledge", qos.RECORDED)
        self.pub_event = self.node.create_publisher(WorldEvent, "/world/events", qos.RECORDED)
        self.pub_clock = self.node.create_publisher(Clock, "/clock", qos.RECORDED)

    def forge_step(self) -> None:
        """``forge`` mode: one of each forgery per step (from step 1 on), counted by kind."""
        Command, KnowledgeState, WorldEvent = self.forge_types
        k = self.step
        if k < 1:
            return
        kind = k % 6
        if kind == 0:
            obs = Observation(step=k, knowledge_expected=0, x=1.0, y=1.0, theta=0.0, carrying=-1,
                              carrying_colour=255)
            obs.knowledge_sent = [0] * self.robots
            obs.robot_xy = [1.0]  # one coordinate: an IndexError in the brain before the checks
            self.pub_obs.publish(obs)
            far = Observation(step=0xFFFFFFFF, knowledge_expected=0, x=1.0, y=1.0, theta=0.0, carrying=-1,
                              carrying_colour=255)
            far.knowledge_sent = [0] * self.robots
            self.pub_obs.publish(far)
            self.sent["forged_observation"] = self.sent.get("forged_observation", 0) + 2
        elif kind == 1:
            self.pub_cmd.publish(Command(step=k, action=0, target_id=-1, knowledge_sent=1000))
            self.sent["forged_command"] = self.sent.get("forged_command", 0) + 1
        elif kind == 2:
            for ahead in (1, 2):
                self.publish("prefill", self.response(k + ahead, 1, self.names[-1], valid_subtree(1),
                                                      self.names[0], 1, query_id=1))
        elif kind == 3:
            self.pub_state.publish(KnowledgeState(step=k, robot="robot_0", kind="I", learned_at=[-1, -1, -1, -1],
                                                  event="graft", event_colour=0, grafted=0xFFFFFFFF))
            self.sent["forged_state"] = self.sent.get("forged_state", 0) + 1
        elif kind == 4:
            burst = 100 if not self.sent.get("forged_delivery") else 1
            for _ in range(burst):
                self.pub_event.publish(WorldEvent(step=k, kind=2, robot=0, other=-1, target=0, colour=0))
            self.sent["forged_delivery"] = self.sent.get("forged_delivery", 0) + burst
        else:
            clock = Clock()
            clock.clock.sec = 1_000_000
            self.pub_clock.publish(clock)
            self.sent["forged_clock"] = self.sent.get("forged_clock", 0) + 1

    def first_setup(self) -> None:
        from ephem_interfaces.msg import CommandBatch, KnowledgeState, ObservationBatch, WorldEvent

        self.first_types = (CommandBatch, KnowledgeState, ObservationBatch, WorldEvent)
        self.pub_commands = self.node.create_publisher(CommandBatch, "/world/commands", qos.BATCH)
        self.pub_observations = self.node.create_publisher(ObservationBatch, "/world/observations", qos.BATCH)
        self.pub_state = self.node.create_publisher(KnowledgeState, "/robot_0/knowledge", qos.RECORDED)
        self.pub_event = self.node.create_publisher(WorldEvent, "/world/events", qos.RECORDED)
        # The per-robot transport's topics too (nobody reads them with the batch transport).
        from ephem_interfaces.msg import Command

        self.first_command = Command
        robot = min(8, self.robots - 1)
        self.pub_robot_command = self.node.create_publisher(Command, f"/robot_{robot}/command", qos.STEP)
        self.pub_robot_observation = self.node.create_publisher(Observation, "/robot_1/observation", qos.STEP)

    def count(self, category: str, n: int = 1) -> None:
        self.sent[category] = self.sent.get(category, 0) + n

    def first_step(self) -> None:
        """``first`` mode: well-formed forgeries for steps k and k + 1, before the genuine messages."""
        CommandBatch, KnowledgeState, ObservationBatch, WorldEvent = self.first_types
        k, n = self.step, self.robots
        if k < 1:
            return
        for ahead in (0, 1):  # the slots of the step the robots send next, and the one after
            for j, sender in enumerate(self.names):
                asker = self.names[(j + 1) % n]
                self.publish("prefill", self.response(k + ahead, 1, sender, valid_subtree(j), asker, j % 4,
                                                      query_id=1 + k % 3))
                self.publish("prefill", KnowledgeQuery(step=k + ahead, seq=2, query_id=k, asker=sender, x=-1234.5,
                                                       y=1.0, colour=(j + 1) % 4))
        robot = min(8, n - 1)
        host = f"agents_{n // 2}_{n - 1}" if robot >= n // 2 else f"agents_0_{n // 2 - 1}"
        self.pub_commands.publish(CommandBatch(step=k, host=host, robots=[robot], linear=[0.7], angular=[0.0],
                                               action=[0], target_id=[-1],
                                               knowledge_sent=[4 * n if k % 2 else 0]))
        self.count("forged_command_batch")
        batch = ObservationBatch(step=k + 1, knowledge_expected=0, knowledge_sent=[0] * n, pose=[1.0] * (3 * n),
                                 carrying=[-1] * n, carrying_colour=[255] * n, target_offsets=[0] * (n + 1),
                                 robot_offsets=[0] * (n + 1))
        self.pub_observations.publish(batch)
        self.count("forged_observation_batch")
        self.pub_robot_command.publish(self.first_command(step=k, action=0, target_id=-1,
                                                          knowledge_sent=4 * n if k % 2 else 0))
        self.count("forged_command")
        observation = Observation(step=k + 1, knowledge_expected=0, x=1.0, y=1.0, theta=0.0, carrying=-1,
                                  carrying_colour=255)
        observation.knowledge_sent = [0] * n
        self.pub_robot_observation.publish(observation)
        self.count("forged_observation")
        self.pub_state.publish(KnowledgeState(step=k, robot="robot_0", kind="I", learned_at=[k, -1, -1, -1],
                                              event="graft", event_colour=0, learned_mask=1, grafted=1,
                                              learned_direct=1))
        self.count("forged_state")
        self.pub_event.publish(WorldEvent(step=k, kind=1, robot=0, other=-1, target=k % 50, colour=0))
        self.count("forged_event")

    def flood_step(self) -> None:
        """Per-step mode: the quota for the step just announced (from step 1 on, see ``tick``)."""
        if self.step < 1:
            return
        self.flooded += 1
        for _ in range(self.per_step):
            self.publish(*next(self.cycle)())
        if self.big_every_steps > 0 and self.step % self.big_every_steps == 0:
            self.publish("oversized", self.response(self.step - 1, 1, self.names[0], BIG, self.names[-1], 0))

    def tick(self, now: float) -> None:
        # From step 1 on: the flood stamps most messages with the step being
        # collected (the last /clock - 1); at step 0 that would be the current
        # step, whose genuine messages are not sent yet (the race mode's spoof).
        if self.step < 1 or self.mode != "flood" or self.per_step > 0:
            return
        category, message = next(self.cycle)()
        self.publish(category, message)
        if self.big_every > 0 and now >= self.next_big:
            self.next_big = now + self.big_every
            self.publish("oversized", self.response(self.step - 1, 1, self.names[0], BIG, self.names[-1], 0))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", type=int, required=True, help="robots in the trial (names to spoof)")
    parser.add_argument("--mode", choices=("flood", "race", "forge", "first"), default="flood")
    parser.add_argument("--per-step", type=int, default=0,
                        help="flood messages per /clock step heard (0: flood at --rate per second instead)")
    parser.add_argument("--big-every-steps", type=int, default=0,
                        help="steps between 1 MB strings in per-step mode (0: none)")
    parser.add_argument("--rate", type=float, default=2000.0, help="flood messages per second")
    parser.add_argument("--big-every", type=float, default=0.5, help="seconds between 1 MB strings (0: none)")
    parser.add_argument("--duration", type=float, default=600.0, help="seconds at most")
    args = parser.parse_args()
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    node = rclpy.create_node("rogue")
    rogue = Rogue(node, args.robots, args.mode, args.rate, args.big_every, args.per_step, args.big_every_steps)
    executor = EventsExecutor()
    executor.add_node(node)
    start = time.monotonic()
    deadline = start + args.duration
    period = 1.0 / args.rate if args.rate > 0 else 1.0
    next_send = time.monotonic()
    attack_started = None
    while not stop["now"] and time.monotonic() < deadline:
        clocked = rogue.step < 0 or args.mode != "flood" or args.per_step > 0  # nothing to send on a timer
        wait = 0.05 if clocked else max(0.0, min(0.005, next_send - time.monotonic()))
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
                                  "heard": rogue.heard, "last_step": rogue.step, "flooded_steps": rogue.flooded,
                                  "per_step": rogue.per_step}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
