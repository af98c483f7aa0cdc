"""A hostile peer: floods /knowledge/query and /knowledge/response with bad and spoofed messages.

    rogue_peer.py --robots N [--mode flood|race|forge|first] [--per-step K] [--big-every-steps B]
                  [--rate MSGS_PER_S] [--big-every S] [--duration S] [-- AGENTS_ARGUMENTS]

With ``-- AGENTS_ARGUMENTS`` (the tests) it rides in an agents process: the
arguments after ``--`` are those of ``agents`` (``--config ... --robots 5-9``),
that process hosts those robots honestly, and the rogue is a node of its own
(``rogue``) beside them. Its host steps the rogue with its robots: when the
host's barrier lets its robots take step k, the rogue sends step k's attack
first, and the robots take the step only once the rogue is done with it
(what it waits for: below). The world applies no step's commands before
that process's, so how much the rogue sends, and when, is fixed by the
trial, not by the machine's speed; rmw_fastrtps publishes synchronously,
so the attack of step k is on its way before the robots' commands of k
are. The host says hello only once the rogue's publishers are matched by
the readers they attack (each agents process's host and ``--recorders``
recorders). The process ends with the trial, and prints
``RESULT {"sent": {category: count}, ...}`` on stdout.

Without ``--`` (benches) it is a node of its own that reads ``/clock`` and
attacks until SIGINT, SIGTERM or ``--duration``.

When it starts listening (at step 0) it subscribes to the knowledge topics
and the robots' commands, then to every robot's latched ``/robot_<i>/tree``,
and lets its host take step 0 only once it holds every robot's tree: a robot's
process announces the rogue's subscriptions to its writers in the order
they were made, so the tree proves its knowledge and command writers reach
the rogue too. From step 1 on it hears every genuine message.

``flood`` (the default) sends ``--per-step`` messages for every step k it
hears from step 1 on (the kinds below in this order, round robin from the
first at each step; and a 1 MB string every ``--big-every-steps`` steps),
so the flood's size is a function of the trial's length; or, with
``--per-step 0``, at ``--rate`` messages/s of wall-clock time (a 1 MB string
every ``--big-every`` seconds), for benches. Every kind is refused for one
reason, whatever the timing (the world holds step k until the rogue is
done with it, so a robot is collecting step k or k + 1 when these arrive):

* ``foreign_sender``: responses and queries from names that are no robot
  of the trial (``rogue_7``, ``""``, a 40-digit robot number, a 10 kB name);
* ``malformed`` / ``nested`` / ``unknown_behaviour`` / ``unsolicited``:
  responses claiming a real robot's name, with malformed strings, a
  4000-character nesting (past the codec's depth bound), behaviour names
  outside the whitelist (``exec``, ``import``), and query ids nobody asked;
  with seq numbers out of range (0, 4N + 1, 2^32 - 1): refused as such;
* ``not_announced``: a real robot's name, step k and seq 4N, the largest
  in range, which no robot of a test trial ever reaches (the tests check the
  clean run): held, then refused as not announced when its step is collected;
* ``repeated``: the same message again: refused as a repeat;
* ``window``: stamps k + 2, k + 3, k + 50 and 2^32 - 1, beyond any robot's window;
* ``oversized``: a 1 MB subtree string (every ``--big-every-steps`` steps,
  or every ``--big-every`` seconds);
* ``echo``: every genuine message of step s >= 1, replayed with the same
  (sender, step, seq) and a poisoned content at step s + 2, when it is
  outside every robot's window (the rogue lets step s + 2 be taken only once
  it has heard every message of step s, as counted by the robots' commands).

``forge`` (issue 15, items 6-9) forges the lockstep and the recorded
topics, once per ``/clock`` step k from step 1 on, round robin: an
observation for robot_1 with a 1-element ``robot_xy`` stamped k + 1 (before
the genuine one of k + 1 exists) and one stamped 2^32 - 1; a command for
robot_2 of step k with ``knowledge_sent`` 1000; knowledge responses claiming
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
query of step >= 1 it hears, it answers at once as the last robot (the M
robot of the test configs, which answers every query), with the seq number
that robot will use in the next step, before that robot has ticked
(``answer_*``); the subtree cycles through malformed, another colour's
valid tree, too deep and unknown behaviour. At every ``/clock`` k it also
pre-places (``preplace_*``), for steps k+1..k+4, seq 1 and 2 of that robot
answering the last open query of an asker (seq 2 with a query id nobody
asked). Whatever arrives first takes the (sender, step, seq) slot, and the
genuine message is refused as a repeat.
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
from ephem_interfaces.msg import Command, CommandBatch, KnowledgeQuery, KnowledgeResponse, Observation
from std_msgs.msg import String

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
OURS = -1234.5  # the x of every flood message: how the rogue tells its own from the robots'
READY = 0xFFFFFFFF  # CommandBatch.READY: an agents process's hello
# The rogue floods without flow control: its writers drop their oldest unacknowledged sample rather
# than wait for a slow reader (a robot's knowledge writer keeps every sample: ephem_core.ros.qos).
FLOOD = qos.reliable(4096)
WAIT_LIMIT = 20.0  # s a step's acknowledgement waits for what it needs before the rogue gives up on it


class Rogue:
    def __init__(self, node, robots: int, mode: str, rate: float, big_every: float, per_step: int = 0,
                 big_every_steps: int = 0, recorders: int = 1):
        self.node = node
        self.transport = "batch"  # first mode: which lockstep topics must be matched before step 0
        self.per_step = per_step
        self.big_every_steps = big_every_steps
        self.recorders = recorders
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
        self.pub_q = node.create_publisher(KnowledgeQuery, "/knowledge/query", FLOOD)
        self.pub_r = node.create_publisher(KnowledgeResponse, "/knowledge/response", FLOOD)
        self.listening = False
        self.trees: set[str] = set()  # robots whose latched tree arrived (their writers reach us)
        self.heard_at: dict[int, int] = {}  # step -> genuine knowledge messages heard stamped with it
        self.genuine_at: dict[int, list] = {}  # flood: genuine messages of a step, echoed two steps later
        self.sent_at: dict[int, dict[int, int]] = {}  # step -> {robot index: knowledge_sent} from the commands
        self.waits_given_up = 0
        self.next_big = 0.0
        self.kinds = self.generators()
        self.counter = itertools.count(1)
        self.race_payloads = itertools.cycle(["malformed", "other_colour", "nested", "unknown"])
        self.open_queries: dict[str, KnowledgeQuery] = {}  # race: last query of each asker, until answered
        self.queries_in: dict[int, int] = {}  # race: queries heard per step (the latest step only)
        self.raced = -1
        self.peer: HostedPeer | None = None
        self.due = -1  # the step its host waits for (hosted), -1: none
        self.due_since = 0.0
        if mode == "forge":
            self.forge_setup()
        elif mode == "first":
            self.first_setup()

    # ------------------------------------------------------------ peering

    def matched(self) -> bool:
        """Every reader this rogue attacks is matched: each agents process's host and the recorders on the
        knowledge topics (every such reader the graph shows, at least one host), ...."""
        knowledge = max(1 + self.recorders, self.node.count_subscribers(self.pub_q.topic_name),
                        self.node.count_subscribers(self.pub_r.topic_name))
        if min(self.pub_q.get_subscription_count(), self.pub_r.get_subscription_count()) < knowledge:
            return False
        if self.mode == "forge":  # robot_1, the world, and the recorder on the recorded topics
            return (self.pub_obs.get_subscription_count() >= 1 and self.pub_cmd.get_subscription_count() >= 1
                    and min(p.get_subscription_count() for p in (self.pub_state, self.pub_event, self.pub_clock))
                    >= self.recorders)
        if self.mode == "first":  # the world, an agents process, and the recorder on the recorded topics
            lockstep = ((self.pub_commands, self.pub_observations) if self.transport == "batch"
                        else (self.pub_robot_command, self.pub_robot_observation))  # the world, robot_1
            return (min(p.get_subscription_count() for p in lockstep) >= 1
                    and min(p.get_subscription_count() for p in (self.pub_state, self.pub_event)) >= self.recorders)
        return True

    def on_step(self, step: int) -> None:
        self.take_step(step)
        self.due, self.due_since = step, time.monotonic()

    def ready_to_ack(self) -> bool:
        """What the due step waits for (bounded by WAIT_LIMIT)."""
        step = self.due
        if self.listens() and len(self.trees) < self.robots:
            ready = False  # step 0: not every robot's writers are known to reach us yet
        elif self.mode == "flood" and step >= 3:  # every genuine message of step - 2 heard (then echoed)
            counts = self.sent_at.get(step - 2, {})
            ready = len(counts) == self.robots and self.heard_at.get(step - 2, 0) >= sum(counts.values())
        else:
            ready = True
        if not ready and time.monotonic() - self.due_since > WAIT_LIMIT:
            self.waits_given_up += 1
            print(f"rogue: gave up waiting at step {step}", file=sys.stderr, flush=True)
            return True
        return ready

    def ack_if_ready(self) -> None:
        if self.due >= 0 and self.ready_to_ack():
            step, self.due = self.due, -1
            if self.mode == "flood" and self.per_step > 0:
                self.echo(step - 2)
            self.peer.ack(step)

    def listens(self) -> bool:
        return self.mode in ("flood", "race")

    # ------------------------------------------------------------ listening

    def on_clock(self, message: Clock) -> None:
        """Not hosted: /clock as it comes (a forged one of ours at 10^6 s ignored)."""
        if message.clock.sec >= 1_000_000:
            return
        step = round((message.clock.sec * 1_000_000_000 + message.clock.nanosec) / 10_000_000)
        if step > self.step:
            self.take_step(step)

    def take_step(self, step: int) -> None:
        self.step = step
        if self.mode == "race":
            self.race(step)
        elif self.mode == "forge":
            self.forge_step()
        elif self.mode == "first":
            self.first_step()
        elif self.per_step > 0:
            self.flood_step()
        if not self.listening:
            self.listen()

    def listen(self) -> None:
        """Subscribe only now: before step 0 the robots and the world count the readers of their topics."""
        self.listening = True
        if self.listens():
            node = self.node
            node.create_subscription(KnowledgeQuery, "/knowledge/query", self.on_query, qos.KNOWLEDGE)
            node.create_subscription(KnowledgeResponse, "/knowledge/response", self.on_response, qos.KNOWLEDGE)
            node.create_subscription(CommandBatch, "/world/commands", self.on_command_batch, qos.BATCH)
            node.create_subscription(Observation, "/robot_0/observation", self.on_observation, qos.STEP)
            for i, name in enumerate(self.names):
                node.create_subscription(Command, f"/{name}/command", self.command_of(i), qos.STEP)
            # Last: the latched trees arrive once a robot's process has taken the subscriptions above.
            for name in self.names:
                node.create_subscription(String, f"/{name}/tree", self.tree_of(name), qos.LATCHED)
        print("rogue attacking", file=sys.stderr, flush=True)

    def tree_of(self, name: str):
        return lambda message: self.trees.add(name)

    def command_of(self, index: int):
        def callback(message: Command) -> None:
            self.sent_at.setdefault(message.step, {})[index] = message.knowledge_sent

        return callback

    def on_command_batch(self, message: CommandBatch) -> None:
        if message.step == READY:
            return
        counts = self.sent_at.setdefault(message.step, {})
        for index, sent in zip(message.robots, message.knowledge_sent, strict=True):
            counts[int(index)] = int(sent)

    def on_observation(self, message: Observation) -> None:
        self.announced = list(message.knowledge_sent)

    def genuine(self, name: str) -> bool:
        return name in self.names

    def heard_genuine(self, message) -> None:
        self.heard += 1
        self.heard_at[message.step] = self.heard_at.get(message.step, 0) + 1
        if self.mode == "flood" and message.step >= 1:
            self.genuine_at.setdefault(message.step, []).append(message)

    def on_query(self, message: KnowledgeQuery) -> None:
        if not self.genuine(message.asker) or message.x == OURS:
            return  # our own
        self.heard_genuine(message)
        if self.mode == "race" and message.step >= 1:
            self.race_answer(message)

    def on_response(self, message: KnowledgeResponse) -> None:
        if not self.genuine(message.responder) or message.x == OURS:
            return
        query = self.open_queries.get(message.asker)
        if (query is not None and query.query_id == message.query_id and message.subtree.startswith("ephem/1 seq(sense")
                and (message.x != query.x or message.y != query.y)):  # a genuine answer (not one of ours) closed it
            del self.open_queries[message.asker]
        if self.mode == "race":
            self.heard += 1  # (a race spoof is heard here too: not counted per step)
            return
        self.heard_genuine(message)

    def echo(self, step: int) -> None:
        """Replay every genuine message of ``step`` (now outside every robot's window) with a poisoned content."""
        for message in self.genuine_at.pop(step, []):
            if isinstance(message, KnowledgeQuery):
                self.publish("echo", KnowledgeQuery(step=message.step, seq=message.seq, query_id=message.query_id + 7,
                                                    asker=message.asker, x=OURS, y=0.0,
                                                    colour=(message.colour + 1) % 4))
            else:
                self.publish("echo", KnowledgeResponse(step=message.step, seq=message.seq, query_id=message.query_id,
                                                       responder=message.responder, asker=message.asker, x=OURS,
                                                       y=0.0, colour=message.colour, subtree=MALFORMED[3]))

    # ------------------------------------------------------------ sending

    def publish(self, category: str, message) -> None:
        (self.pub_q if isinstance(message, KnowledgeQuery) else self.pub_r).publish(message)
        self.sent[category] = self.sent.get(category, 0) + 1

    def response(self, step: int, seq: int, responder: str, subtree: str, asker: str = "robot_0",
                 colour: int = 0, query_id: int | None = None) -> KnowledgeResponse:
        return KnowledgeResponse(step=max(0, step) & 0xFFFFFFFF, seq=seq & 0xFFFFFFFF,
                                 query_id=(next(self.counter) + 100_000 if query_id is None else query_id),
                                 responder=responder, asker=asker, x=OURS, y=0.0, colour=colour % 256,
                                 subtree=subtree)

    def generators(self):
        """The flood's kinds in order; each returns (category, message) for the current step."""
        n = self.robots

        def name(k: int) -> str:
            return self.names[k % n]

        out_of_range = [0, 4 * n + 1, 0xFFFFFFFF]  # refused whatever the step
        unannounced = 4 * n  # in range, but more than any robot of the tests sends in a step
        k = itertools.count()
        last = {}

        def foreign():
            i = next(k)
            sender = ["rogue_7", "", "robot_" + "9" * 40, "x" * 10_000][i % 4]
            if i % 2:
                return "foreign_sender", KnowledgeQuery(step=max(0, self.step - 1), seq=1, query_id=i,
                                                        asker=sender, x=OURS, y=0.0, colour=i % 4)
            return "foreign_sender", self.response(self.step - 1, 1, sender, valid_subtree(i), name(i), i % 4)

        def malformed():
            i = next(k)
            return "malformed", self.response(self.step - 1, out_of_range[i % 3], name(i),
                                              MALFORMED[i % len(MALFORMED)], name(i + 1), i % 4)

        def nested():
            i = next(k)
            return "nested", self.response(self.step - 1, out_of_range[i % 3], name(i), NESTED, name(i + 1), 0)

        def unknown():
            i = next(k)
            return "unknown_behaviour", self.response(self.step - 1, out_of_range[i % 3], name(i),
                                                      UNKNOWN[i % len(UNKNOWN)], name(i + 1), 0)

        def unsolicited():
            i = next(k)
            return "unsolicited", self.response(self.step - 1, out_of_range[i % 3], name(i), valid_subtree(i),
                                                name(i + 1), i % 4, query_id=900_000 + i)

        def not_announced():
            i = next(k)
            if i % 2:
                message = KnowledgeQuery(step=self.step, seq=unannounced, query_id=77_000 + i, asker=name(i),
                                         x=OURS, y=0.0, colour=i % 4)
            else:
                message = self.response(self.step, unannounced, name(i), valid_subtree(i), name(i + 1), i % 4)
            last["message"] = message
            return "not_announced", message

        def repeated():
            return "repeated", last["message"]

        def window():
            i = next(k)
            step = [self.step + 50, self.step + 3, 0xFFFFFFFF, self.step + 2][i % 4]
            return "window", self.response(step, 1, name(i), valid_subtree(i), name(i + 1), i % 4)

        return [foreign, malformed, nested, unknown, unsolicited, not_announced, repeated, window]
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
        self.publish(f"answer_{payload}", self.spoof(query.step + 1, seq, sender, self.payload(payload, query.colour),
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
            self.publish(f"preplace_{payload}", self.spoof(target, 1, sender, self.payload(payload, query.colour),
                                                       query, query.query_id))
            self.publish("preplace_unsolicited", self.spoof(target, 2, sender, valid_subtree(query.colour), query,
                                                        query.query_id + 5000))

    def forge_setup(self) -> None:
        from ephem_interfaces.msg import KnowledgeState, WorldEvent

        self.forge_types = (Command, KnowledgeState, WorldEvent)
        self.pub_obs = self.node.create_publisher(Observation, "/robot_1/observation", qos.STEP)
        self.pub_cmd = self.node.create_publisher(Command, "/robot_2/command", qos.STEP)
        self.pub_state = self.node.create_publisher(KnowledgeState, "/knowledge/states", qos.KNOWLEDGE)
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
            # Stamped k + 1: the world publishes the genuine observation of k + 1 only after
            # the rogue's host has taken step k, so this one always arrives first and meets the checks.
            obs = Observation(step=k + 1, knowledge_expected=0, x=1.0, y=1.0, theta=0.0, carrying=-1,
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
        self.pub_state = self.node.create_publisher(KnowledgeState, "/knowledge/states", qos.KNOWLEDGE)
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
                                               knowledge_sent=[4 * n if k % 2 else 0], states_published=[0]))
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
        for i in range(self.per_step):  # the kinds in order, from the first at every step
            self.publish(*self.kinds[i % len(self.kinds)]())
        if self.big_every_steps > 0 and self.step % self.big_every_steps == 0:
            self.publish("oversized", self.response(self.step - 1, 1, self.names[0], BIG, self.names[-1], 0))

    def tick(self, now: float) -> None:
        # From step 1 on: the flood stamps most messages with the step being
        # collected (the last /clock - 1); at step 0 that would be the current
        # step, whose genuine messages are not sent yet (the race mode's spoof).
        if self.step < 1 or self.mode != "flood" or self.per_step > 0:
            return
        self.ticks = getattr(self, "ticks", 0) + 1
        self.publish(*self.kinds[self.ticks % len(self.kinds)]())
        if self.big_every > 0 and now >= self.next_big:
            self.next_big = now + self.big_every
            self.publish("oversized", self.response(self.step - 1, 1, self.names[0], BIG, self.names[-1], 0))


class HostedPeer:
    """The rogue's steps, as its host's barrier releases them; ``ack`` lets the host take the step."""

    def __init__(self, on_step):
        self.on_step = on_step
        self.step = -1  # the last step handed to the rogue
        self.acked = -1  # the last step the rogue is done with

    def offer(self, step: int) -> None:
        if step > self.step:
            self.step = step
            self.on_step(step)

    def ack(self, step: int) -> None:
        self.acked = max(self.acked, step)


def hosted(args: argparse.Namespace, agents_argv: list[str]) -> int:
    """Run ``agents agents_argv`` with the rogue beside its robots, stepped by their host (module docstring).

    The agents process is ephem's own (``ephem_agent.agents_main``); only its
    host class is this file's subclass, which holds each release of the
    barrier until the rogue has attacked that step, and the rogue's node is
    spun with the process's nodes.
    """
    import rclpy.node

    from ephem_agent import agents_main, host_node
    from ephem_core.ros import spin as ros_spin

    hosted_rogue: dict[str, Rogue] = {}
    base = host_node.AgentsHost

    class RogueHost(base):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            rogue = Rogue(rclpy.node.Node("rogue"), args.robots, args.mode, args.rate, args.big_every,
                          args.per_step, args.big_every_steps, args.recorders)
            rogue.transport = args.transport
            rogue.peer = HostedPeer(rogue.on_step)
            hosted_rogue["rogue"] = rogue
            self.rogue = rogue
            self.held: list = []  # releases of the barrier the rogue is not done with yet

        def short(self) -> list[str]:
            out = super().short()
            if not out and not self.rogue.matched():
                out.append("the rogue's publishers not matched by the readers they attack")
            return out

        def take(self, release) -> None:
            self.held.append(release)
            self.take_held()

        def release(self) -> None:
            super().release()
            self.take_held()

        def take_held(self) -> None:
            while self.held:
                release = self.held[0]
                self.rogue.peer.offer(release.step)
                self.rogue.ack_if_ready()
                if self.rogue.peer.acked < release.step:
                    return  # retried on the next message or barrier tick
                self.held.pop(0)
                base.take(self, release)

    host_node.AgentsHost = RogueHost  # agents_main imports it when it starts its nodes
    # The rogue is a node of this process: its host must hear it from DDS, so this process's participant
    # matches its own writers (its robots' messages then come back from DDS too, the other path of the host).
    init = ros_spin.init
    ros_spin.init = lambda program, ros_args, *a, **kw: init(program, ros_args, *a, **{
        **kw, "ignore_local_endpoints": False})
    spin = ros_spin.spin
    ros_spin.spin = lambda nodes, **kw: spin([*nodes, hosted_rogue["rogue"].node], **kw)
    started = time.monotonic()
    code = agents_main.main(agents_argv)
    rogue = hosted_rogue["rogue"]
    print_result(rogue, time.monotonic() - started)
    return code


def print_result(rogue: Rogue, elapsed: float) -> None:
    total = sum(rogue.sent.values())
    print("RESULT " + json.dumps({"sent": rogue.sent, "total": total, "seconds": round(elapsed, 2),
                                  "rate": round(total / elapsed, 1) if elapsed > 0 else 0.0,
                                  "heard": rogue.heard, "last_step": rogue.step, "flooded_steps": rogue.flooded,
                                  "per_step": rogue.per_step,
                                  "acked": rogue.peer.acked if rogue.peer is not None else -1,
                                  "waits_given_up": rogue.waits_given_up}), flush=True)


def standalone(args: argparse.Namespace) -> int:
    """A node of its own reading ``/clock`` (benches): until SIGINT, SIGTERM or ``--duration``."""
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    node = rclpy.create_node("rogue")
    rogue = Rogue(node, args.robots, args.mode, args.rate, args.big_every, args.per_step, args.big_every_steps,
                  args.recorders)
    rogue.transport = args.transport
    node.create_subscription(Clock, "/clock", rogue.on_clock, qos.RECORDED)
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
    # Take what already arrived before counting (what was heard is part of the result).
    for _ in range(100):
        seen = rogue.heard
        executor.spin_once(timeout_sec=0.05)
        if rogue.heard == seen:
            break
    print_result(rogue, elapsed)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def main() -> int:
    argv = sys.argv[1:]
    own, agents_argv = (argv[:argv.index("--")], argv[argv.index("--") + 1:]) if "--" in argv else (argv, None)
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", type=int, required=True, help="robots in the trial (names to spoof)")
    parser.add_argument("--mode", choices=("flood", "race", "forge", "first"), default="flood")
    parser.add_argument("--transport", choices=("batch", "per-robot"), default="batch",
                        help="first: the trial's transport (whose topics must be matched before step 0)")
    parser.add_argument("--per-step", type=int, default=0,
                        help="flood messages per step (0: flood at --rate per second instead)")
    parser.add_argument("--big-every-steps", type=int, default=0,
                        help="steps between 1 MB strings in per-step mode (0: none)")
    parser.add_argument("--rate", type=float, default=2000.0, help="flood messages per second")
    parser.add_argument("--big-every", type=float, default=0.5, help="seconds between 1 MB strings (0: none)")
    parser.add_argument("--duration", type=float, default=600.0, help="seconds at most (not hosted)")
    parser.add_argument("--recorders", type=int, default=1, help="recorders reading the attacked topics (default 1)")
    args = parser.parse_args(own)
    return standalone(args) if agents_argv is None else hosted(args, agents_argv)


if __name__ == "__main__":
    sys.exit(main())
