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
the tick, ask) and this module changes the tree only through the brain's own
graft and prune, so grafting still happens between ticks only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from ephem_agent.buffer import OverheardBuffer
from ephem_agent.codec import parse, serialize
from ephem_agent.subtree import Node, handled_colour, subtree_hash
from ephem_core.config.brain import BrainConfig
from ephem_core.errors import SubtreeParseError
from ephem_core.messages import KnowledgeResponse, KnowledgeState

if TYPE_CHECKING:
    from ephem_agent.brain import Brain

# Per-robot counters of the modes (fields of KnowledgeState, docs/interfaces.md).
COUNTERS = ("learned_direct", "learned_buffered", "learned_passive", "borrowed", "released", "overheard",
            "buffer_dropped")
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
    """A robot's learning mode: its rules, its ebu buffer and its qra borrowed subtrees."""

    def __init__(self, config: BrainConfig):
        self.mode = config.learning_mode
        self.rules = RULES[self.mode]
        self.buffer = (OverheardBuffer(config.buffer_duration, config.buffer_size, config.eviction,
                                       config.check_period)
                       if self.rules.eavesdrop == "buffer" else None)
        self.borrowed: dict[int, bool] = {}  # qra: colour -> has carried a target of it since borrowing

    @property
    def buffer_mask(self) -> int:
        return self.buffer.mask if self.buffer is not None else 0

    # ------------------------------------------------------------ learning

    def learn(self, brain: Brain, node: Node, colour: int, step: int, states: list[KnowledgeState], how: str,
              quiet: bool = False) -> bool:
        """Graft ``node`` for ``colour`` into memory if the memory manager agrees; True if grafted.

        ``how`` is ``direct``, ``buffered`` or ``passive`` (the counter and the graft state's reason).
        A refusal is a ``duplicate`` or ``reject`` state, unless ``quiet`` (an overheard answer the
        robot never asked for: refusing it is no event).
        """
        digest = subtree_hash(serialize(node))
        decision = brain.memory.decide_graft(colour, digest, brain.innate, brain.in_use())
        if not decision.accept:
            if quiet:
                return False
            if decision.duplicate:
                brain.counts["duplicates"] += 1
                states.append(brain.state(step, "duplicate", colour, decision.reason))
            else:
                brain._reject(step, colour, decision.reason, states)
            return False
        if decision.evict is not None:
            brain._prune(decision.evict)
            brain.counts["evicted"] += 1
            states.append(brain.state(step, "evict", decision.evict))
        brain.memory.add(colour, digest, step)
        brain._graft(node, colour)
        # Known now: an open query for the colour is done (late answers are recognised by id),
        # and a buffered copy is superseded.
        brain.queries.pop(colour, None)
        brain.sighted.discard(colour)  # known now: if it is forgotten in view, the robot asks again
        if self.buffer is not None:
            self.buffer.take(colour)
        brain.counts["grafted"] += 1
        brain.counts[HOW[how]] += 1
        states.append(brain.state(step, "graft", colour, how))
        return True

    @staticmethod
    def has_room_unasked(brain: Brain, colour: int) -> bool:
        """Whether a subtree the robot did not ask for (overheard, buffered) may be grafted now.

        The rule a query obeys (``Brain.may_learn``): a free learned slot, open
        queries for other colours holding theirs, or with ``ask_when_full`` any
        learned slot (then the graft evicts by policy).
        """
        if brain.capacity is None:
            return True
        if brain.config.ask_when_full:
            return brain.capacity > 0
        asked_others = sum(1 for c in brain.queries if c != colour)
        return len(brain.memory.held) + asked_others < brain.capacity

    def answered(self, brain: Brain, node: Node, colour: int, step: int, states: list[KnowledgeState]) -> None:
        """The accepted answer to this robot's own open query for ``colour``."""
        if self.rules.keeps:
            self.learn(brain, node, colour, step, states, "direct")
            return
        # qra: use it for this encounter only. Not in memory, so not in learned_mask (Knowledge%
        # stays innate), and never passed on (brain.shareable).
        brain._graft(node, colour)
        brain.queries.pop(colour, None)
        self.borrowed[colour] = False
        brain.counts["borrowed"] += 1
        states.append(brain.state(step, "borrow", colour))

    def overheard(self, brain: Brain, response: KnowledgeResponse, step: int, states: list[KnowledgeState]) -> None:
        """A response in range addressed to another robot (eu grafts it, ebu buffers it)."""
        colour = response.colour
        if not self.rules.eavesdrop or not 0 <= colour < 4 or colour in brain.known:
            return
        if self.buffer is not None and colour in self.buffer:
            return
        node, why = parse_answer(response)
        if node is None:
            brain._reject(step, colour, f"bad subtree (overheard): {why}", states)
            return
        if self.buffer is None:
            if self.has_room_unasked(brain, colour):
                self.learn(brain, node, colour, step, states, "passive", quiet=True)
            return
        offer = self.buffer.decide(colour)
        if not offer.stored:
            return
        if offer.evicted is not None:
            self.buffer.take(offer.evicted)
            brain.counts["buffer_dropped"] += 1
            states.append(brain.state(step, "buffer_evict", offer.evicted))
        self.buffer.put(colour, node, step)
        brain.counts["overheard"] += 1
        states.append(brain.state(step, "buffer", colour))

    # ------------------------------------------------------------ upkeep

    def expire(self, brain: Brain, step: int, states: list[KnowledgeState]) -> None:
        """The memory manager's turn for the buffer: drop entries older than buffer_duration."""
        if self.buffer is None or not self.buffer.entries:
            return
        for colour in self.buffer.expired(step):
            brain.counts["buffer_dropped"] += 1
            states.append(brain.state(step, "buffer_expire", colour))

    def release_finished(self, brain: Brain, step: int, states: list[KnowledgeState]) -> None:
        """qra: drop each borrowed subtree whose encounter is over (before the tick).

        Over = the robot carried a target of the colour and carries it no more
        (delivered, or dropped), or it never picked one and sees none any more
        (it gave up).
        """
        if not self.borrowed:
            return
        obs = brain.ctx.obs
        for colour in sorted(self.borrowed):
            if obs.carrying_colour == colour:
                self.borrowed[colour] = True
                continue
            if not self.borrowed[colour] and colour in obs.target_colours:
                continue
            del self.borrowed[colour]
            brain._prune(colour)
            brain.counts["released"] += 1
            states.append(brain.state(step, "release", colour))

    def to_ask(self, brain: Brain, colours: list[int], step: int, states: list[KnowledgeState]) -> list[int]:
        """Of the unknown colours met this tick, those still to ask for: ebu grafts buffered ones instead."""
        if self.buffer is None or not self.buffer.entries:
            return colours
        left = []
        for colour in colours:
            if colour not in self.buffer or not self.has_room_unasked(brain, colour):
                left.append(colour)  # no room: it stays buffered (and the brain will not ask either)
                continue
            entry = self.buffer.take(colour)
            assert entry is not None
            self.learn(brain, entry.node, colour, step, states, "buffered")
        return left

    def shareable(self, colour: int) -> bool:
        """Whether the robot may answer with its subtree for ``colour`` (not a qra borrowing)."""
        return colour not in self.borrowed
