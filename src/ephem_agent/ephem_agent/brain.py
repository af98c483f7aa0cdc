"""The robot brain: one BT, its knowledge, and the query/response protocol.

One API for both backends::

    command, outbox, states = brain.step(observation, inbox)

``inbox`` holds the knowledge messages of the previous step (any order; the
brain applies the canonical order itself). ``outbox`` holds the messages to
broadcast this step. ``states`` holds one :class:`KnowledgeState` per change
of knowledge in this step (empty when nothing changed).

Within a step the order is fixed, and it is what makes both backends equal:
1. close queries whose timeout has passed;
2. handle the inbox: answer queries for known colours from robots in range;
   graft the first valid response to each of our open queries;
3. the memory manager forgets expired subtrees (deferred while in use);
4. tick the tree;
5. turn unknown colours seen into queries.
Grafting and pruning therefore always happen between ticks.
"""

from __future__ import annotations

import random
from collections import OrderedDict
from dataclasses import dataclass

import py_trees
from py_trees.common import Access, Status

from ephem_agent import fast_tick
from ephem_core.arena import ArenaGeometry
from ephem_agent.behaviours import CONTEXT_KEY, RobotContext, robot_too_close
from ephem_agent.codec import parse, serialize
from ephem_core.config.brain import BrainConfig
from ephem_core.errors import SubtreeParseError
from ephem_agent.link import LossyLink
from ephem_agent.memory import EphemeralMemory
from ephem_core.messages import (
    COLOURS,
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
from ephem_agent.subtree import Node, colour_handler, handled_colour, harm, subtree_hash
from ephem_agent.trees import build, handler_name, innate_colours, robot_tree

MAX_REMEMBERED_QUERIES = 64  # query ids kept to tell late answers from unsolicited ones


@dataclass(slots=True)
class OpenQuery:
    query_id: int
    colour: int
    expires: int  # first step at which the query is closed
    answered: bool = False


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
        self.memory = EphemeralMemory(config.memory_duration, config.memory_size, config.eviction, config.check_period)
        self.ctx = RobotContext(name=name, config=config, arena=arena, rng=random.Random(seed))
        namespace = "/" + name
        self._blackboard = py_trees.blackboard.Client(name=name, namespace=namespace)
        self._blackboard.register_key(key=CONTEXT_KEY, access=Access.WRITE)
        self._blackboard.set(CONTEXT_KEY, self.ctx, overwrite=True)
        self.tree, self.knowledge = robot_tree(name, namespace)
        self.tree.setup()
        self.walk = self.tree.root.children[-1]
        self.idle_ticked = False
        self.namespace = namespace
        self.handlers: dict[int, py_trees.behaviour.Behaviour] = {}
        self.strings: dict[int, str] = {}  # canonical subtree string per known colour
        self.queries: dict[int, OpenQuery] = {}  # open queries by colour
        self.asked: OrderedDict[int, int] = OrderedDict()  # query id -> colour, recent ones
        self.seq = 0
        self.query_counter = 0
        self.counts = dict(queries_sent=0, responses_sent=0, grafted=0, forgotten=0, evicted=0, rejected=0, duplicates=0)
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
        self.idle_ticked = False  # the tree changed: the next tick is a full one
        self.handlers[colour] = behaviour
        self.strings[colour] = serialize(node)
        self.ctx.known.add(colour)

    def _prune(self, colour: int) -> None:
        behaviour = self.handlers.pop(colour)
        self.tree.prune_subtree(behaviour.id)
        self.idle_ticked = False
        del self.strings[colour]
        self.ctx.known.discard(colour)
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

    def step(self, obs: Observation, inbox: list[KnowledgeMessage]) -> tuple[Command, list[KnowledgeMessage], list[KnowledgeState]]:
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

        if self.queries:
            for colour in [c for c, q in self.queries.items() if q.expires <= step]:
                del self.queries[colour]

        if self.link is not None:
            inbox = self.link.deliver(step, inbox)
        if inbox and self.config.sharing:
            for message in canonical_order(inbox):
                if isinstance(message, KnowledgeQuery):
                    self._on_query(message, step, outbox)
                else:
                    self._on_response(message, step, states)

        memory = self.memory
        if memory.held and (step % memory.check_period == 0 or memory.deferred):
            for colour, _why in memory.due(step, self.in_use()):
                self._prune(colour)
                self.counts["forgotten"] += 1
                states.append(self.state(step, "forget", colour))

        ctx.reset_command()
        # An idle robot (free, no target in sight, nobody too close) whose last
        # tick was idle too would see the same statuses come out of a tick as
        # went in: avoid, every sense and ask fail, walk keeps running. Only
        # walk's update has an effect, so only it runs ("tick what can change";
        # tests/agent/test_fast_tick.py checks it against py_trees' tick).
        idle = (obs.carrying == NO_TARGET and not obs.target_colours
                and not robot_too_close(obs, self.config.avoid_distance))
        if self.py_trees_tick:
            for _ in self.tree.root.tick():
                pass
        elif idle and self.idle_ticked:
            self.walk.update()
        else:
            fast_tick.tick(self.tree.root)
        self.idle_ticked = idle
        if self.handlers:
            self.running = {c for c, h in self.handlers.items() if h.status is Status.RUNNING}
            for colour in ctx.sensed:
                memory.touch(colour, step)

        if ctx.asked and self.config.sharing:
            for colour in ctx.asked:
                if colour not in self.queries:
                    self._ask(colour, step, outbox)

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

    def _ask(self, colour: int, step: int, outbox: list[KnowledgeMessage]) -> None:
        self.query_counter += 1
        qid = self.query_counter
        self.queries[colour] = OpenQuery(qid, colour, step + self.config.query_timeout)
        self.asked[qid] = colour
        while len(self.asked) > MAX_REMEMBERED_QUERIES:
            self.asked.popitem(last=False)
        obs = self.ctx.obs
        outbox.append(KnowledgeQuery(step, self._next_seq(), qid, self.name, obs.x, obs.y, colour))
        self.counts["queries_sent"] += 1

    def _on_query(self, query: KnowledgeQuery, step: int, outbox: list[KnowledgeMessage]) -> None:
        if query.asker == self.name or query.colour not in self.strings:
            return
        if not self._in_range(query.x, query.y):
            return
        obs = self.ctx.obs
        outbox.append(
            KnowledgeResponse(
                step, self._next_seq(), query.query_id, self.name, query.asker,
                obs.x, obs.y, query.colour, self.strings[query.colour],
            )
        )
        self.counts["responses_sent"] += 1

    def _on_response(self, response: KnowledgeResponse, step: int, states: list[KnowledgeState]) -> None:
        if response.asker != self.name or response.responder == self.name:
            return  # not for us (eavesdropping is not modelled)
        if not self._in_range(response.x, response.y):
            return  # out of communication range: never heard
        colour = response.colour
        open_query = self.queries.get(colour) if 0 <= colour < 4 else None
        if open_query is None or open_query.query_id != response.query_id:
            if self.asked.get(response.query_id) == colour:
                return  # a late answer to a query we already closed
            self._reject(step, colour, "unsolicited: no open query with this id and colour", states)
            return
        if open_query.answered:
            return  # the first answer in canonical order won
        try:
            node = parse(response.subtree)
            if handled_colour(node) != colour:
                raise SubtreeParseError("subtree handles another colour than asked", 0)
        except SubtreeParseError as error:
            self._reject(step, colour, f"bad subtree: {error}", states)
            return
        danger = harm(node, colour, self.ctx.arena)
        if danger:  # well-formed but wrong for this world: the query stays open, another answer may come
            self._reject(step, colour, f"bad subtree: {danger}", states)
            return
        digest = subtree_hash(serialize(node))
        decision = self.memory.decide_graft(colour, digest, self.innate, self.in_use())
        open_query.answered = True
        if not decision.accept:
            if decision.reason.startswith("duplicate"):
                self.counts["duplicates"] += 1
                states.append(self.state(step, "duplicate", colour, decision.reason))
            else:
                self._reject(step, colour, decision.reason, states)
            return
        if decision.evict is not None:
            self._prune(decision.evict)
            self.counts["evicted"] += 1
            states.append(self.state(step, "evict", decision.evict))
        self.memory.add(colour, digest, step)
        self._graft(node, colour)
        # Answered: the query closes, so the colour can be asked for again as
        # soon as it is forgotten or evicted (late answers are recognised by id).
        del self.queries[colour]
        self.counts["grafted"] += 1
        states.append(self.state(step, "graft", colour))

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
            event=event, event_colour=colour, reason=reason, **self.counts,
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
