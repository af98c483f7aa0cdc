"""The robot brain: one BT, its knowledge, and the query/response protocol.

One API for both backends::

    command, outbox, states = brain.step(observation, inbox)

``inbox`` holds the knowledge messages of the previous step (any order; the
brain applies the canonical order itself). ``outbox`` holds the messages to
broadcast this step. ``states`` holds one :class:`KnowledgeState` per change
of knowledge in this step (empty when nothing changed).

Within a step the order is fixed, and it is what makes both backends equal:
1. close queries whose lifetime has passed;
2. handle the inbox: answer queries for known colours from robots in range,
   each query once; graft the first valid response to each of our open
   queries, which closes it (later answers to it are counted and dropped);
3. the memory manager forgets expired subtrees (deferred while in use);
4. tick the tree;
5. turn unknown colours seen into queries, and announce open ones again.
Grafting and pruning therefore always happen between ticks.

The brain is three modules along its seams: what the robot knows
(:mod:`ephem_agent.knowledge`: subtrees, memory, its knowledge record), the
exchange protocol (:mod:`ephem_agent.exchange`: queries owed and expected, a
pure state machine) and this step, which ties them to the py_trees tree.

The exchange (KT-BT's semantics, docs/brain.md):

- **Asking.** A robot asks about a colour when it sees a target of that
  colour it does not know, whatever else it sees or does (Ask is the tree's
  first child), provided it has room to learn it (``memory_size`` counts
  innate colours too; ``ask_when_full`` lifts this). It does not ask again
  while that query is open, nor during the same sighting after the query
  expired: only when it meets the colour again (a sighting is the run of
  steps the colour stays in view).
- **Open window.** A query is open for ``query_timeout`` iterations. While it
  is open and unanswered the asker announces it again (same id) every
  ``query_repeat_period`` iterations, so any knower that comes within
  ``comm_range`` during its lifetime hears it. Each robot answers a query
  (asker, id) at most once.
- **One answer.** The asker grafts the first valid answer and closes the
  query: one learning event per answered query.
"""

from __future__ import annotations

import random

import py_trees
from py_trees.common import Access, Status

from ephem_agent import fast_tick
from ephem_agent.context import CONTEXT_KEY, RobotContext
from ephem_agent.entry_sensing import EntrySensor
from ephem_agent.exchange import DELIVERY, LATE, QUERY, TEACH, UNSOLICITED, OpenQuery, Pause, QueryBook
from ephem_agent.knowledge import KnowledgeStore, KnowledgeViews
from ephem_agent.learning import Learning, parse_answer
from ephem_agent.link import LossyLink
from ephem_agent.steady import SteadyTicks
from ephem_agent.subtree import Node, harm
from ephem_agent.trees import robot_tree
from ephem_core.arena import ArenaGeometry
from ephem_core.config.brain import BrainConfig
from ephem_core.messages import (
    ACTION_DROP,
    ACTION_PICK,
    NO_COLOUR,
    NO_TARGET,
    Command,
    KnowledgeMessage,
    KnowledgeQuery,
    KnowledgeResponse,
    KnowledgeState,
    Observation,
    canonical_order,
)

__all__ = ["Brain", "OpenQuery"]


class Brain(KnowledgeViews):
    """Everything one robot thinks. No ROS: the nodes and the engine drive it."""

    def __init__(
        self,
        name: str,
        kind: str,
        config: BrainConfig,
        arena: ArenaGeometry,
        seed: int,
        reach: float | None = None,
    ):
        self.name = name
        self.kind = kind
        self.config = config
        self.ctx = RobotContext(name=name, config=config, arena=arena, rng=random.Random(seed))
        self.book = QueryBook(config)
        self.pause = Pause(config.wait_iterations, config.cooldown_iterations)
        self.pauses = config.wait_iterations + config.cooldown_iterations > 0
        self.teaches = config.answers == "free_teacher"
        self.entry = EntrySensor() if config.sensing == "on_entry" else None
        self.idle_walk = 0  # consecutive random-walk ticks since the last pickup or learning (forgetting idle_walk)
        self._grafted_seen = 0
        namespace = "/" + name
        self._blackboard = py_trees.blackboard.Client(name=name, namespace=namespace)
        self._blackboard.register_key(key=CONTEXT_KEY, access=Access.WRITE)
        self._blackboard.set(CONTEXT_KEY, self.ctx, overwrite=True)
        robot = robot_tree(name, namespace, hold=config.wait_iterations > 0)
        self.tree, self.knowledge = robot.tree, robot.knowledge
        self.tree.setup()
        self.steady = SteadyTicks(robot.ask, robot.walk, config.avoid_distance)
        self.store = KnowledgeStore(name, kind, config, arena, config.pick_reach if reach is None else reach,
                                    self.ctx.known, robot, namespace, self.steady.tree_changed)
        # The steady replay knows the earlier behaviours only (ephem_agent.steady).
        self.replayable = (config.sensing, config.motion, config.wait_iterations) == ("in_view", "smooth", 0)
        self.namespace = namespace
        self.learning = Learning(config, self.store, self.book, self.in_use)
        self.running: set[int] = set()  # colours whose branch was RUNNING at the last tick
        self.started = False
        self._closed = False
        self.seq = 0
        self.refused: dict[str, int] = {}  # messages the ROS shell refused since the last step, by reason
        lossy = config.link_loss > 0 or config.link_delay > 0
        self.link = LossyLink(seed, config.link_loss, config.link_delay, config.link_max_delay) if lossy else None
        # True ticks through py_trees' own generators; the default, fast_tick,
        # gives the same statuses and commands at a fraction of the cost.
        self.py_trees_tick = False

    def in_use(self) -> set[int]:
        carried = self.ctx.obs.carrying_colour
        used = set(self.running)
        if carried != NO_COLOUR:
            used.add(carried)
        return used

    def tree_text(self) -> str:
        return py_trees.display.unicode_tree(self.tree.root)

    # ----------------------------------------------------------------- the step

    def step(self, obs: Observation, inbox: list[KnowledgeMessage],
             ordered: bool = False) -> tuple[Command, list[KnowledgeMessage], list[KnowledgeState]]:
        """One step (the module docstring); ``ordered``: the caller vouches that ``inbox`` is in canonical order.

        The in-process engine sorts a step's messages once for all brains;
        sorting them again in each brain was a tenth of a brain's time.
        """
        step = obs.step
        self.ctx.obs = obs
        self.seq = 0  # knowledge messages are numbered 1..n within each step
        outbox: list[KnowledgeMessage] = []
        states: list[KnowledgeState] = []
        self._open(step, states)
        self.book.expire(step)
        self._hear(step, inbox, ordered, outbox, states)
        self._upkeep(step, states)
        self._perceive(obs, step)
        self._tick(obs)
        self._after_tick(obs, step, states)
        if self.learning.rules.interacts:
            self._ask_unknown(obs, step, outbox, states)
        command = Command(step, self.ctx.linear, self.ctx.angular, self.ctx.action, self.ctx.target_id, len(outbox))
        return command, outbox, states

    def _open(self, step: int, states: list[KnowledgeState]) -> None:
        """The spawn record of the first step, and the refusals the ROS shell reported."""
        if not self.started:
            self.started = True
            states.append(self.state(step, "spawn"))
        for reason, count in sorted(self.refused.items()):
            self.counts["rejected"] += count
            states.append(self.state(step, "reject", NO_COLOUR, reason))
        self.refused.clear()

    def _hear(self, step: int, inbox: list[KnowledgeMessage], ordered: bool, outbox: list[KnowledgeMessage],
              states: list[KnowledgeState]) -> None:
        """Handle the previous step's knowledge messages, in canonical order."""
        if self.link is not None:
            inbox = self.link.deliver(step, inbox)
            ordered = False  # delayed messages join the step's
        if not inbox or not self.learning.rules.interacts:
            return
        known = self.strings  # the same dict as _on_query's: a graft earlier in this inbox shows
        requests: list[KnowledgeQuery] = []
        for message in inbox if ordered else canonical_order(inbox):
            if isinstance(message, KnowledgeQuery):
                if self.teaches:
                    requests.append(message)
                elif message.colour in known:  # _on_query answers nothing else (checked here: most are not)
                    self._on_query(message, step, outbox)
            else:
                self._on_response(message, step, states)
        if requests:
            self._teach_first(requests, step, outbox)

    def _teach_first(self, requests: list[KnowledgeQuery], step: int, outbox: list[KnowledgeMessage]) -> None:
        """Answers free_teacher: a free robot teaches the first requester in range, if it knows its colour.

        Free = not asking, waiting, cooling down or carrying. The first
        requester is the first in canonical order (lowest robot id), whatever
        colour it asked for (KTBT section 2, "Who answers").
        """
        obs = self.ctx.obs
        if obs.carrying != NO_TARGET or (self.pauses and self.pause.paused(step)):
            return
        first = next((q for q in requests if q.asker != self.name and self._in_range(q.x, q.y)), None)
        if first is not None and first.colour in self.strings:
            self._on_query(first, step, outbox)
    def _perceive(self, obs: Observation, step: int) -> None:
        """What the behaviours read besides the observation: the pause and the latched target."""
        ctx = self.ctx
        ctx.waiting = self.pauses and self.pause.waiting(step)
        if self.entry is not None:
            enabled = obs.carrying == NO_TARGET and not (self.pauses and self.pause.cooling(step))
            ctx.latched, ctx.latched_colour = self.entry.update(obs, enabled)

    def _after_tick(self, obs: Observation, step: int, states: list[KnowledgeState]) -> None:
        """A delivery starts a pause; idle forgetting counts random-walk ticks and may reset the memory."""
        ctx = self.ctx
        if self.pauses and ctx.action == ACTION_DROP and obs.carrying != NO_TARGET:
            self.pause.start(step, DELIVERY)
        if self.config.forgetting != "idle_walk" or self.config.memory_duration is None:
            return
        grafted = self.counts["grafted"]
        if grafted != self._grafted_seen or obs.carrying != NO_TARGET or ctx.action == ACTION_PICK:
            self._grafted_seen = grafted
            self.idle_walk = 0  # KTBT section 4: a pickup or a learning resets the clock
        elif ctx.walked:
            self.idle_walk += 1
        if self.idle_walk >= self.config.memory_duration and self.memory.held:
            for colour in self.store.forget_all_learned():
                self.store.record(states, step, "forget", colour, counter="forgotten")
            self.idle_walk = 0

    def _upkeep(self, step: int, states: list[KnowledgeState]) -> None:
        """The memory manager's turn: forget expired subtrees, expire buffered ones, end borrowings."""
        memory = self.memory
        if memory.held and (step % memory.check_period == 0 or memory.deferred):
            for colour, _why in memory.due(step, self.in_use()):
                self.store.prune(colour)
                self.store.record(states, step, "forget", colour, counter="forgotten")
        learning = self.learning
        if learning.has_upkeep:
            learning.expire(step, states)
            learning.release_finished(self.ctx.obs, step, states)

    def _tick(self, obs: Observation) -> None:
        """Tick the tree (or replay a steady tick, ephem_agent.steady)."""
        ctx = self.ctx
        ctx.reset_command()
        # A tick from a steady state (walking, or carrying to the zone) into the same
        # one changes no status: only its effects are applied (ephem_agent.steady).
        replayed = self.steady.advance(obs, ctx, replay=self.replayable and not self.py_trees_tick)
        if self.py_trees_tick:
            for _ in self.tree.root.tick():
                pass
        elif not replayed:
            fast_tick.tick(self.tree.root)
        if not replayed and self.handlers:  # a replayed tick left every status as it was
            self.running = {c for c, h in self.handlers.items() if h.status is Status.RUNNING}
        for colour in ctx.sensed:
            self.memory.touch(colour, obs.step)

    def _ask_unknown(self, obs: Observation, step: int, outbox: list[KnowledgeMessage],
                     states: list[KnowledgeState]) -> None:
        """Turn unknown colours seen into queries, and announce open ones again."""
        book = self.book
        book.in_view(obs.target_colours)
        if self.ctx.asked and not (self.pauses and self.pause.paused(step)):
            asking = self._ask_requester if self.teaches else self._ask_open_window
            for colour in self.learning.to_ask(self.ctx.asked, step, states):
                asking(colour, step, outbox)
        for query in book.due(step):
            self._send_query(query, step, outbox, first=False)

    def _ask_open_window(self, colour: int, step: int, outbox: list[KnowledgeMessage]) -> None:
        """Answers any_knower: ask once per sighting, if a graft could follow."""
        if self.book.may_ask(colour) and self.may_learn():
            self._send_query(self.book.ask(colour, step), step, outbox)
            if self.pauses:
                self.pause.start(step, QUERY)

    def _ask_requester(self, colour: int, step: int, outbox: list[KnowledgeMessage]) -> None:
        """Answers free_teacher: one query at a time, then the wait (a full robot still asks).

        A full robot cannot be taught (the teacher checks the learner's room,
        KTBT section 2), which ephem's query carries no field for: its query
        is announced once, so it counts, and never repeated.
        """
        if self.pause.requesting(step) or colour in self.book.queries:
            return
        query = self.book.ask(colour, step)
        if not self.has_room():
            query.next_announce = query.expires
        self._send_query(query, step, outbox)
        self.pause.start(step, QUERY)

    def has_room(self) -> bool:
        """Whether one more learned colour fits the memory size (innate colours counted)."""
        return self.capacity is None or len(self.memory.held) < self.capacity

    # ----------------------------------------------------------------- protocol

    def _in_range(self, x: float, y: float) -> bool:
        obs = self.ctx.obs
        dx, dy = x - obs.x, y - obs.y
        r = self.config.comm_range
        return dx * dx + dy * dy <= r * r

    def _next_seq(self) -> int:
        self.seq += 1
        return self.seq

    def may_learn(self) -> bool:
        """Whether one more query could end in a graft without evicting.

        Open queries hold their slot: a robot with one free slot that sees
        two unknown colours asks about the nearer one only. With
        ``ask_when_full`` any learned slot at all is enough.
        """
        if self.capacity is None:
            return True
        if self.config.ask_when_full:
            return self.capacity > 0
        return len(self.memory.held) + len(self.queries) < self.capacity

    def _send_query(self, query: OpenQuery, step: int, outbox: list[KnowledgeMessage], first: bool = True) -> None:
        obs = self.ctx.obs
        outbox.append(KnowledgeQuery(step, self._next_seq(), query.query_id, self.name, obs.x, obs.y, query.colour))
        if first:
            self.counts["queries_sent"] += 1

    def _on_query(self, query: KnowledgeQuery, step: int, outbox: list[KnowledgeMessage]) -> None:
        if query.asker == self.name or query.colour not in self.strings or not self.learning.shareable(query.colour):
            return
        if not self._in_range(query.x, query.y) or not self.book.owe_answer(query.asker, query.query_id, step):
            return
        obs = self.ctx.obs
        outbox.append(
            KnowledgeResponse(
                step, self._next_seq(), query.query_id, self.name, query.asker,
                obs.x, obs.y, query.colour, self.strings[query.colour],
            )
        )
        self.counts["responses_sent"] += 1
        if self.pauses:
            self.pause.start(step, TEACH)

    def _on_response(self, response: KnowledgeResponse, step: int, states: list[KnowledgeState]) -> None:
        if response.responder == self.name or not self._in_range(response.x, response.y):
            return  # our own, or out of communication range: never heard
        if response.asker != self.name:
            self.learning.overheard(response, step, states)  # eu and ebu eavesdrop; others ignore it
            return
        colour = response.colour
        verdict = self.book.classify(colour, response.query_id)
        if verdict == LATE:
            return  # the query is closed (answered or expired): counted, dropped
        if verdict == UNSOLICITED:
            self.store.reject(states, step, colour, "unsolicited: no open query with this id and colour")
            return
        node = self._valid_answer(response, step, states)
        if node is None:  # the query stays open, another answer may come
            return
        # The first valid answer closes the query, whatever becomes of it (grafted, borrowed,
        # a duplicate or refused): one learning event per answered query; later answers are
        # late answers, and the colour can be asked for again once forgotten or evicted.
        self.book.settle(colour)  # answered: if it is forgotten in view, the robot asks again
        # Grafted (qru, eu, ebu) or borrowed (qra).
        self.learning.answered(node, colour, step, states)

    def _valid_answer(self, response: KnowledgeResponse, step: int, states: list[KnowledgeState]) -> Node | None:
        """The answer's subtree if it parses and is safe in this world, else None (a reject record)."""
        node, why = parse_answer(response)
        if node is None:
            self.store.reject(states, step, response.colour, f"bad subtree: {why}")
            return None
        danger = harm(node, response.colour, self.ctx.arena)
        if danger:  # well-formed but wrong for this world
            self.store.reject(states, step, response.colour, f"bad subtree: {danger}")
            return None
        return node

    def refuse(self, reason: str, count: int = 1) -> None:
        """Count messages the transport refused before the brain saw them (reported next step)."""
        self.refused[reason] = self.refused.get(reason, 0) + count

    def close(self) -> None:
        """Release the robot's blackboard entries (many trials may share a process). Idempotent."""
        if self._closed:
            return
        self._closed = True
        for behaviour in self.tree.root.iterate():
            for client in behaviour.blackboards:
                client.unregister(clear=False)
        self._blackboard.unregister(clear=True)
