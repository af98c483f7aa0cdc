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
from collections import OrderedDict
from dataclasses import dataclass

import py_trees
from py_trees.common import Access, Status

from ephem_agent import fast_tick
from ephem_core.arena import ArenaGeometry
from ephem_agent.behaviours import CONTEXT_KEY, RobotContext
from ephem_agent.codec import serialize
from ephem_core.config.brain import BrainConfig
from ephem_agent.learning import COUNTERS as LEARNING_COUNTERS
from ephem_agent.learning import Learning, parse_answer
from ephem_agent.link import LossyLink
from ephem_agent.memory import EphemeralMemory
from ephem_agent.steady import SteadyTicks
from ephem_core.messages import (
    COLOURS,
    NO_COLOUR,
    Command,
    KnowledgeMessage,
    KnowledgeQuery,
    KnowledgeResponse,
    KnowledgeState,
    Observation,
    canonical_order,
)
from ephem_agent.subtree import Node, colour_handler, harm
from ephem_agent.trees import build, handler_name, innate_colours, robot_tree

MAX_REMEMBERED_QUERIES = 64  # query ids kept to tell late answers from unsolicited ones


@dataclass(slots=True)
class OpenQuery:
    """One of our questions, from its first announcement until answered or expired."""

    query_id: int
    colour: int
    expires: int  # first step at which the query is closed unanswered
    next_announce: int  # step of its next repeat


class Brain:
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
        self.innate = innate_colours(kind)
        self.reach = config.pick_reach if reach is None else reach
        # memory_size counts every colour known: k innate colours leave size - k learned slots.
        self.capacity = None if config.memory_size is None else max(0, config.memory_size - len(self.innate))
        self.memory = EphemeralMemory(config.memory_duration, self.capacity, config.eviction, config.check_period)
        self.ctx = RobotContext(name=name, config=config, arena=arena, rng=random.Random(seed))
        namespace = "/" + name
        self._blackboard = py_trees.blackboard.Client(name=name, namespace=namespace)
        self._blackboard.register_key(key=CONTEXT_KEY, access=Access.WRITE)
        self._blackboard.set(CONTEXT_KEY, self.ctx, overwrite=True)
        self.tree, self.knowledge = robot_tree(name, namespace)
        self.tree.setup()
        self.steady = SteadyTicks(self.tree.root.children[0], self.tree.root.children[-1], config.avoid_distance)
        self.namespace = namespace
        self.handlers: dict[int, py_trees.behaviour.Behaviour] = {}
        self.strings: dict[int, str] = {}  # canonical subtree string per known colour
        self.queries: dict[int, OpenQuery] = {}  # open queries by colour
        # A step at or before which no open query expires or is due to be announced again (a lower
        # bound: closing a query leaves it, _announce_open makes it exact), so that a step with
        # open queries but nothing due for them skips both scans.
        self.query_due = 0
        self.asked: OrderedDict[int, int] = OrderedDict()  # query id -> colour, recent ones
        self.sighted: set[int] = set()  # colours asked about during their current sighting
        self.answered_queries: dict[tuple[str, int], int] = {}  # (asker, query id) we answered -> step to forget it
        self.late_answers = 0  # answers to our queries after the first (or after expiry): dropped
        self.repeats_sent = 0  # announcements of open queries after their first
        self.seq = 0
        self.query_counter = 0
        self.counts = dict(queries_sent=0, responses_sent=0, grafted=0, forgotten=0, evicted=0, rejected=0, duplicates=0)
        self.counts.update(dict.fromkeys(LEARNING_COUNTERS, 0))
        self.learning = Learning(config)  # the learning mode's rules, ebu buffer, qra borrowings
        self.running: set[int] = set()  # colours whose branch was RUNNING at the last tick
        self.started = False
        self._closed = False
        self.refused: dict[str, int] = {}  # messages the ROS shell refused since the last step, by reason
        lossy = config.link_loss > 0 or config.link_delay > 0
        self.link = LossyLink(seed, config.link_loss, config.link_delay, config.link_max_delay) if lossy else None
        # True ticks through py_trees' own generators; the default, fast_tick,
        # gives the same statuses and commands at a fraction of the cost.
        self.py_trees_tick = False
        for colour in sorted(self.innate):
            self._graft(self.innate_subtree(colour), colour)

    # ----------------------------------------------------------------- knowledge

    def innate_subtree(self, colour: int) -> Node:
        zx, zy = self.ctx.arena.zone_centre(colour)
        return colour_handler(colour, zx, zy, self.config.deliver_radius, self.reach)

    @property
    def known(self) -> set[int]:
        return self.ctx.known

    def learned_mask(self) -> int:
        return sum(1 << c for c in self.memory.held)

    def innate_mask(self) -> int:
        return sum(1 << c for c in self.innate)

    def _graft(self, node: Node, colour: int) -> None:
        """Insert a colour's subtree into the knowledge selector (between ticks only)."""
        behaviour = build(node, self.namespace, handler_name(colour))
        py_trees.trees.setup(behaviour)
        index = sum(1 for c in self.handlers if (c in self.innate, -c) > (colour in self.innate, -colour))
        self.tree.insert_subtree(behaviour, self.knowledge.id, index)
        self.handlers[colour] = behaviour
        self.steady.tree_changed(self.handlers)  # the next tick is a full one
        self.strings[colour] = serialize(node)
        self.ctx.known.add(colour)

    def _prune(self, colour: int) -> None:
        behaviour = self.handlers.pop(colour)
        self.tree.prune_subtree(behaviour.id)
        self.steady.tree_changed(self.handlers)
        del self.strings[colour]
        self.ctx.known.discard(colour)
        if colour in self.memory.held:  # a qra borrowing never was
            self.memory.remove(colour)

    def in_use(self) -> set[int]:
        obs = self.ctx.obs
        used = set(self.running)
        if obs is not None and obs.carrying_colour != NO_COLOUR:
            used.add(obs.carrying_colour)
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
        ctx = self.ctx
        ctx.obs = obs
        self.seq = 0  # knowledge messages are numbered 1..n within each step
        outbox: list[KnowledgeMessage] = []
        states: list[KnowledgeState] = []
        if not self.started:
            self.started = True
            states.append(self.state(step, "spawn"))
        if self.refused:
            for reason, count in sorted(self.refused.items()):
                self.counts["rejected"] += count
                states.append(self.state(step, "reject", NO_COLOUR, reason))
            self.refused.clear()

        if self.queries and self.query_due <= step:
            for colour in [c for c, q in self.queries.items() if q.expires <= step]:
                del self.queries[colour]
        if self.answered_queries and step % self.config.check_period == 0:
            self.answered_queries = {key: until for key, until in self.answered_queries.items() if until > step}

        if self.link is not None:
            inbox = self.link.deliver(step, inbox)
            ordered = False  # delayed messages join the step's
        learning = self.learning
        if inbox and learning.rules.interacts:
            known = self.strings  # the same dict as _on_query's: a graft earlier in this inbox shows
            for message in inbox if ordered else canonical_order(inbox):
                if isinstance(message, KnowledgeQuery):
                    if message.colour in known:  # _on_query answers nothing else (checked here: most are not)
                        self._on_query(message, step, outbox)
                else:
                    self._on_response(message, step, states)

        memory = self.memory
        if memory.held and (step % memory.check_period == 0 or memory.deferred):
            for colour, _why in memory.due(step, self.in_use()):
                self._prune(colour)
                self.counts["forgotten"] += 1
                states.append(self.state(step, "forget", colour))
        if learning.buffer is not None or learning.borrowed:  # else both have nothing to do
            learning.expire(self, step, states)
            learning.release_finished(self, step, states)

        ctx.reset_command()
        # A tick from a steady state (walking, or carrying to the zone) into the same
        # one changes no status: only its effects are applied (ephem_agent.steady).
        replayed = self.steady.advance(obs, ctx, replay=not self.py_trees_tick)
        if self.py_trees_tick:
            for _ in self.tree.root.tick():
                pass
        elif not replayed:
            fast_tick.tick(self.tree.root)
        if not replayed and self.handlers:  # a replayed tick left every status as it was
            self.running = {c for c, h in self.handlers.items() if h.status is Status.RUNNING}
        for colour in ctx.sensed:
            memory.touch(colour, step)

        if learning.rules.interacts:
            if self.sighted:
                # A colour out of view: its next sighting is a new meeting.
                self.sighted.intersection_update(obs.target_colours)
            if ctx.asked:
                for colour in learning.to_ask(self, ctx.asked, step, states):
                    if colour not in self.queries and colour not in self.sighted and self.may_learn():
                        self._ask(colour, step, outbox)
            if self.queries and self.query_due <= step:
                self._announce_open(step, outbox)

        command = Command(step, ctx.linear, ctx.angular, ctx.action, ctx.target_id, len(outbox))
        return command, outbox, states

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

    def _ask(self, colour: int, step: int, outbox: list[KnowledgeMessage]) -> None:
        self.query_counter += 1
        qid = self.query_counter
        config = self.config
        query = OpenQuery(qid, colour, step + config.query_timeout, step + config.query_repeat_period)
        self.queries[colour] = query
        self.query_due = min(self.query_due, query.expires, query.next_announce)
        self.sighted.add(colour)
        self.asked[qid] = colour
        while len(self.asked) > MAX_REMEMBERED_QUERIES:
            self.asked.popitem(last=False)
        obs = self.ctx.obs
        outbox.append(KnowledgeQuery(step, self._next_seq(), qid, self.name, obs.x, obs.y, colour))
        self.counts["queries_sent"] += 1

    def _announce_open(self, step: int, outbox: list[KnowledgeMessage]) -> None:
        """Repeat every open query whose repeat is due (same id, where the asker is now)."""
        obs = self.ctx.obs
        for query in self.queries.values():
            if query.next_announce <= step:
                query.next_announce = step + self.config.query_repeat_period
                outbox.append(KnowledgeQuery(step, self._next_seq(), query.query_id, self.name, obs.x, obs.y,
                                             query.colour))
                self.repeats_sent += 1
        self.query_due = min(min(q.expires, q.next_announce) for q in self.queries.values())

    def _on_query(self, query: KnowledgeQuery, step: int, outbox: list[KnowledgeMessage]) -> None:
        if query.asker == self.name or query.colour not in self.strings or not self.learning.shareable(query.colour):
            return
        if not self._in_range(query.x, query.y):
            return
        key = (query.asker, query.query_id)
        if key in self.answered_queries:
            return  # each robot answers a query once, however often it is announced
        # A query is open query_timeout iterations from its first announcement,
        # which was at or before this one: forgetting it this long after is safe.
        self.answered_queries[key] = step + self.config.query_timeout
        obs = self.ctx.obs
        outbox.append(
            KnowledgeResponse(
                step, self._next_seq(), query.query_id, self.name, query.asker,
                obs.x, obs.y, query.colour, self.strings[query.colour],
            )
        )
        self.counts["responses_sent"] += 1

    def _on_response(self, response: KnowledgeResponse, step: int, states: list[KnowledgeState]) -> None:
        if response.responder == self.name:
            return
        if not self._in_range(response.x, response.y):
            return  # out of communication range: never heard
        if response.asker != self.name:
            self.learning.overheard(self, response, step, states)  # eu and ebu eavesdrop; others ignore it
            return
        colour = response.colour
        open_query = self.queries.get(colour) if 0 <= colour < 4 else None
        if open_query is None or open_query.query_id != response.query_id:
            if self.asked.get(response.query_id) == colour:
                self.late_answers += 1  # the query is closed (answered or expired): counted, dropped
                return
            self._reject(step, colour, "unsolicited: no open query with this id and colour", states)
            return
        node, why = parse_answer(response)
        if node is None:
            self._reject(step, colour, f"bad subtree: {why}", states)
            return
        danger = harm(node, colour, self.ctx.arena)
        if danger:  # well-formed but wrong for this world: the query stays open, another answer may come
            self._reject(step, colour, f"bad subtree: {danger}", states)
            return
        # The first valid answer closes the query, whatever becomes of it (grafted, borrowed,
        # a duplicate or refused): one learning event per answered query; later answers are
        # late answers, and the colour can be asked for again once forgotten or evicted.
        del self.queries[colour]
        self.sighted.discard(colour)  # answered: if it is forgotten in view, the robot asks again
        # Grafted (qru, eu, ebu) or borrowed (qra).
        self.learning.answered(self, node, colour, step, states)

    def refuse(self, reason: str, count: int = 1) -> None:
        """Count messages the transport refused before the brain saw them (reported next step)."""
        self.refused[reason] = self.refused.get(reason, 0) + count

    def _reject(self, step: int, colour: int, reason: str, states: list[KnowledgeState]) -> None:
        self.counts["rejected"] += 1
        states.append(self.state(step, "reject", colour if 0 <= colour < 4 else NO_COLOUR, reason))

    def state(self, step: int, event: str, colour: int = NO_COLOUR, reason: str = "") -> KnowledgeState:
        learned_at = [self.memory.held[c].grafted_at if c in self.memory.held else -1 for c in COLOURS]
        return KnowledgeState(
            step=step, robot=self.name, kind=self.kind,
            innate_mask=self.innate_mask(), learned_mask=self.learned_mask(), learned_at=learned_at,
            event=event, event_colour=colour, reason=reason, buffer_mask=self.learning.buffer_mask, **self.counts,
        )

    def close(self) -> None:
        """Release the robot's blackboard entries (many trials may share a process). Idempotent."""
        if self._closed:
            return
        self._closed = True
        for behaviour in self.tree.root.iterate():
            for client in behaviour.blackboards:
                client.unregister(clear=False)
        self._blackboard.unregister(clear=True)
