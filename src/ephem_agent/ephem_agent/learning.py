"""Learning modes: what a robot does with the answers it receives and overhears.

``brain.learning_mode`` (docs/brain.md, "Learning modes"):

| mode | asks, answers | an answer to its own query | an answer overheard (addressed to another robot) |
|---|---|---|---|
| ``none`` | no | – | – |
| ``qra`` | yes | borrowed for the encounter, then dropped | ignored |
| ``qru`` | yes | grafted (direct learning) | ignored |
| ``eu`` | yes | grafted (direct) | grafted if the colour is unknown (passive learning) |
| ``ebu`` | yes | grafted (direct) | buffered if the colour is unknown; grafted from the buffer, without asking, on meeting the colour (buffered learning) |

The brain calls in at four points of its step (inbox, memory manager, before
the tick, ask). This module changes the tree only through the knowledge
store's graft and prune (:mod:`ephem_agent.knowledge`), and closes queries
through the query book (:mod:`ephem_agent.exchange`): it knows neither the
brain nor the tree, and grafting still happens between ticks only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from ephem_agent.buffer import OverheardBuffer
from ephem_agent.codec import parse, serialize
from ephem_agent.exchange import QueryBook
from ephem_agent.knowledge import KnowledgeStore
from ephem_agent.subtree import Node, handled_colour, subtree_hash
from ephem_core.config.brain import BrainConfig
from ephem_core.errors import SubtreeParseError
from ephem_core.messages import KnowledgeResponse, KnowledgeState, Observation

HOW = {"direct": "learned_direct", "buffered": "learned_buffered", "passive": "learned_passive"}


@dataclass(frozen=True, slots=True)
class ModeRules:
    interacts: bool  # sends queries and answers them
    keeps: bool  # an answer to its own query is grafted into memory (False: borrowed for one encounter)
    eavesdrop: str  # "" (ignores overheard answers), "graft" (eu) or "buffer" (ebu)


RULES = {
    "none": ModeRules(False, True, ""),
    "qra": ModeRules(True, False, ""),
    "qru": ModeRules(True, True, ""),
    "eu": ModeRules(True, True, "graft"),
    "ebu": ModeRules(True, True, "buffer"),
}


# Why an answer whose subtree handles another colour is refused (the text a parse error would give).
WRONG_COLOUR = "subtree handles another colour than asked (at position 0)"


def parse_answer(response: KnowledgeResponse) -> tuple[Node | None, str]:
    """(subtree, "") of a response that handles the colour it claims, else (None, why not)."""
    try:
        node = parse(response.subtree)
        colour = handled_colour(node)  # raises for a tree that is no knowledge subtree
    except SubtreeParseError as error:
        return None, str(error)
    if colour != response.colour:
        return None, WRONG_COLOUR
    return node, ""


class Learning:
    """A robot's learning mode: its rules, its ebu buffer and its qra borrowed subtrees.

    It acts on the robot's knowledge store and query book; ``in_use`` (the
    colours being carried or whose branch runs) is the brain's to say.
    """

    def __init__(self, config: BrainConfig, store: KnowledgeStore, book: QueryBook,
                 in_use: Callable[[], set[int]]):
        self.mode = config.learning_mode
        self.rules = RULES[self.mode]
        self.config = config
        self.store = store
        self.book = book
        self.in_use = in_use
        self.buffer = (OverheardBuffer(config.buffer_duration, config.buffer_size, config.eviction,
                                       config.check_period)
                       if self.rules.eavesdrop == "buffer" else None)
        self.borrowed: dict[int, bool] = {}  # qra: colour -> has carried a target of it since borrowing
        store.buffer_mask = lambda: self.buffer_mask

    @property
    def buffer_mask(self) -> int:
        return self.buffer.mask if self.buffer is not None else 0

    # ------------------------------------------------------------ learning

    def learn(self, node: Node, colour: int, step: int, states: list[KnowledgeState], how: str,
              quiet: bool = False) -> bool:
        """Graft ``node`` for ``colour`` into memory if the memory manager agrees; True if grafted.

        ``how`` is ``direct``, ``buffered`` or ``passive`` (the counter and the graft state's reason).
        A refusal is a ``duplicate`` or ``reject`` state, unless ``quiet`` (an overheard answer the
        robot never asked for: refusing it is no event).
        """
        store = self.store
        digest = subtree_hash(serialize(node))
        decision = store.memory.decide_graft(colour, digest, store.innate, self.in_use())
        if not decision.accept:
            if quiet:
                return False
            if decision.duplicate:
                store.record(states, step, "duplicate", colour, decision.reason, "duplicates")
            else:
                store.reject(states, step, colour, decision.reason)
            return False
        if decision.evict is not None:
            store.prune(decision.evict)
            store.record(states, step, "evict", decision.evict, counter="evicted")
        store.memory.add(colour, digest, step)
        store.graft(node, colour)
        # Known now: an open query for the colour is done (late answers are recognised by id),
        # and a buffered copy is superseded.
        self.book.settle(colour)
        if self.buffer is not None:
            self.buffer.take(colour)
        store.counts["grafted"] += 1
        store.record(states, step, "graft", colour, how, HOW[how])
        return True

    def has_room_unasked(self, colour: int) -> bool:
        """Whether a subtree the robot did not ask for (overheard, buffered) may be grafted now.

        The rule a query obeys (``Brain.may_learn``): a free learned slot, open
        queries for other colours holding theirs, or with ``ask_when_full`` any
        learned slot (then the graft evicts by policy).
        """
        capacity = self.store.capacity
        if capacity is None:
            return True
        if self.config.ask_when_full:
            return capacity > 0
        return len(self.store.memory.held) + self.book.open_count(besides=colour) < capacity

    def answered(self, node: Node, colour: int, step: int, states: list[KnowledgeState]) -> None:
        """The accepted answer to this robot's own open query for ``colour``."""
        if self.rules.keeps:
            self.learn(node, colour, step, states, "direct")
            return
        # qra: use it for this encounter only. Not in memory, so not in learned_mask (Knowledge%
        # stays innate), and never passed on (shareable).
        self.store.graft(node, colour)
        self.book.queries.pop(colour, None)
        self.borrowed[colour] = False
        self.store.record(states, step, "borrow", colour, counter="borrowed")

    def overheard(self, response: KnowledgeResponse, step: int, states: list[KnowledgeState]) -> None:
        """A response in range addressed to another robot (eu grafts it, ebu buffers it)."""
        colour = response.colour
        if not self.rules.eavesdrop or not 0 <= colour < 4 or colour in self.store.known:
            return
        if self.buffer is not None and colour in self.buffer:
            return
        node, why = parse_answer(response)
        if node is None:
            self.store.reject(states, step, colour, f"bad subtree (overheard): {why}")
            return
        if self.buffer is None:
            if self.has_room_unasked(colour):
                self.learn(node, colour, step, states, "passive", quiet=True)
            return
        offer = self.buffer.decide(colour)
        if not offer.stored:
            return
        if offer.evicted is not None:
            self.buffer.take(offer.evicted)
            self.store.record(states, step, "buffer_evict", offer.evicted, counter="buffer_dropped")
        self.buffer.put(colour, node, step)
        self.store.record(states, step, "buffer", colour, counter="overheard")

    # ------------------------------------------------------------ upkeep

    @property
    def has_upkeep(self) -> bool:
        """Whether expire or release_finished could do anything this step."""
        return self.buffer is not None or bool(self.borrowed)

    def expire(self, step: int, states: list[KnowledgeState]) -> None:
        """The memory manager's turn for the buffer: drop entries older than buffer_duration."""
        if self.buffer is None or not self.buffer.entries:
            return
        for colour in self.buffer.expired(step):
            self.store.record(states, step, "buffer_expire", colour, counter="buffer_dropped")

    def release_finished(self, obs: Observation, step: int, states: list[KnowledgeState]) -> None:
        """qra: drop each borrowed subtree whose encounter is over (before the tick).

        Over = the robot carried a target of the colour and carries it no more
        (delivered, or dropped), or it never picked one and sees none any more
        (it gave up).
        """
        for colour in sorted(self.borrowed):
            if obs.carrying_colour == colour:
                self.borrowed[colour] = True
                continue
            if not self.borrowed[colour] and colour in obs.target_colours:
                continue
            del self.borrowed[colour]
            self.store.prune(colour)
            self.store.record(states, step, "release", colour, counter="released")

    def to_ask(self, colours: list[int], step: int, states: list[KnowledgeState]) -> list[int]:
        """Of the unknown colours met this tick, those still to ask for: ebu grafts buffered ones instead."""
        if self.buffer is None or not self.buffer.entries:
            return colours
        left = []
        for colour in colours:
            entry = self.buffer.entries.get(colour)
            if entry is None or not self.has_room_unasked(colour):
                left.append(colour)  # no room: it stays buffered (and the brain will not ask either)
                continue
            self.buffer.take(colour)
            self.learn(entry.node, colour, step, states, "buffered")
        return left

    def shareable(self, colour: int) -> bool:
        """Whether the robot may answer with its subtree for ``colour`` (not a qra borrowing)."""
        return colour not in self.borrowed
