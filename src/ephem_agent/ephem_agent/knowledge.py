"""What one robot knows: its colour subtrees in the tree, its memory of learned ones, its counters.

The knowledge store is the only code that grafts into or prunes from the
robot's knowledge selector, and it does so between ticks only (the brain
calls it before or after a tick, never from a behaviour). It keeps three
views of the same fact in step: the live subtree per colour (``handlers``),
its canonical string (``strings``, what the robot teaches), and the set of
known colours the behaviours read (``known``, the context's own set).

Learned subtrees are also in the memory manager (:mod:`ephem_agent.memory`),
which decides what may be grafted and when a learned subtree is forgotten;
innate ones never are. The store also writes the robot's knowledge record
(:class:`~ephem_core.messages.KnowledgeState`) with its counters.
"""

from __future__ import annotations

from collections.abc import Callable

import py_trees

from ephem_agent.context import RobotContext
from ephem_agent.codec import serialize
from ephem_agent.exchange import OpenQuery, QueryBook
from ephem_agent.memory import EphemeralMemory
from ephem_agent.subtree import Node, colour_handler
from ephem_agent.trees import RobotTree, build, handler_name, innate_colours
from ephem_core.arena import ArenaGeometry
from ephem_core.config.brain import BrainConfig
from ephem_core.messages import COLOURS, NO_COLOUR, KnowledgeState

# Per-robot counters of a knowledge record (fields of KnowledgeState, docs/interfaces.md).
COUNTERS = ("queries_sent", "responses_sent", "grafted", "forgotten", "evicted", "rejected", "duplicates",
            "learned_direct", "learned_buffered", "learned_passive", "borrowed", "released", "overheard",
            "buffer_dropped")


class KnowledgeStore:
    """One robot's colour subtrees, its learned memory and its knowledge record."""

    def __init__(self, name: str, kind: str, config: BrainConfig, arena: ArenaGeometry, reach: float,
                 known: set[int], tree: RobotTree, namespace: str,
                 tree_changed: Callable[[dict[int, py_trees.behaviour.Behaviour]], None]):
        """``tree``: the robot's, whose knowledge selector this store fills (the innate subtrees grafted here)."""
        self.name = name
        self.kind = kind
        self.config = config
        self.arena = arena
        self.reach = reach
        self.innate = innate_colours(kind)
        # memory_size counts every colour known: k innate colours leave size - k learned slots.
        self.capacity = None if config.memory_size is None else max(0, config.memory_size - len(self.innate))
        # Forgetting idle_walk is the brain's (it counts walk ticks); the memory manager ages subtrees.
        duration = config.memory_duration if config.forgetting == "subtree_age" else None
        self.memory = EphemeralMemory(duration, self.capacity, config.eviction, config.check_period)
        self.known = known  # the behaviours' set (RobotContext.known): colours with a subtree
        self.handlers: dict[int, py_trees.behaviour.Behaviour] = {}
        self.strings: dict[int, str] = {}  # canonical subtree string per known colour
        self.counts = dict.fromkeys(COUNTERS, 0)
        self.buffer_mask: Callable[[], int] = lambda: 0  # the learning mode's eavesdrop buffer, if any
        self._tree = tree.tree
        self._selector_id = tree.knowledge.id
        self._namespace = namespace
        self._tree_changed = tree_changed
        for colour in sorted(self.innate):
            self.graft(self.innate_subtree(colour), colour)

    # ------------------------------------------------------------------ facts

    def innate_subtree(self, colour: int) -> Node:
        zx, zy = self.arena.zone_centre(colour)
        return colour_handler(colour, zx, zy, self.config.deliver_radius, self.reach)

    def learned_mask(self) -> int:
        return sum(1 << c for c in self.memory.held)

    def innate_mask(self) -> int:
        return sum(1 << c for c in self.innate)

    def total_known(self) -> int:
        """Colours known now, innate included (what the reference's memory size caps)."""
        return len(self.known)

    # ------------------------------------------------------------ tree edits

    def graft(self, node: Node, colour: int) -> None:
        """Insert a colour's subtree into the knowledge selector (between ticks only).

        Innate subtrees come first, then learned ones, each in colour order:
        colour conditions exclude one another, so the order decides nothing
        but the tree's printout.
        """
        behaviour = build(node, self._namespace, handler_name(colour))
        py_trees.trees.setup(behaviour)
        index = sum(1 for c in self.handlers if (c in self.innate, -c) > (colour in self.innate, -colour))
        self._tree.insert_subtree(behaviour, self._selector_id, index)
        self.handlers[colour] = behaviour
        self._tree_changed(self.handlers)
        self.strings[colour] = serialize(node)
        self.known.add(colour)

    def prune(self, colour: int) -> None:
        """Remove a colour's subtree (and its memory entry, if learned)."""
        behaviour = self.handlers.pop(colour)
        self._tree.prune_subtree(behaviour.id)
        self._tree_changed(self.handlers)
        del self.strings[colour]
        self.known.discard(colour)
        if colour in self.memory.held:  # a qra borrowing never was
            self.memory.remove(colour)

    def forget_all_learned(self) -> list[int]:
        """Reset to the innate tree (the reference's memory reset): the learned colours dropped, in order."""
        dropped = sorted(self.memory.held)
        for colour in dropped:
            self.prune(colour)
        return dropped

    # --------------------------------------------------------------- records

    def state(self, step: int, event: str, colour: int = NO_COLOUR, reason: str = "") -> KnowledgeState:
        held = self.memory.held
        learned_at = [held[c].grafted_at if c in held else -1 for c in COLOURS]
        return KnowledgeState(
            step=step, robot=self.name, kind=self.kind,
            innate_mask=self.innate_mask(), learned_mask=self.learned_mask(), learned_at=learned_at,
            event=event, event_colour=colour, reason=reason, buffer_mask=self.buffer_mask(), **self.counts,
        )

    def record(self, states: list[KnowledgeState], step: int, event: str, colour: int = NO_COLOUR,
               reason: str = "", counter: str = "") -> None:
        """Count ``counter`` (if given) and append the record of ``event``."""
        if counter:
            self.counts[counter] += 1
        states.append(self.state(step, event, colour, reason))

    def reject(self, states: list[KnowledgeState], step: int, colour: int, reason: str) -> None:
        self.record(states, step, "reject", colour if 0 <= colour < 4 else NO_COLOUR, reason, "rejected")


class KnowledgeViews:
    """Read-only views of a robot's knowledge and queries, for whoever holds its brain (tests, tools, nodes).

    The brain keeps the facts in its knowledge store (``store``), its query
    book (``book``) and its context (``ctx``); these name them as before the split.
    """

    store: KnowledgeStore
    book: QueryBook
    ctx: RobotContext


    @property
    def innate(self) -> frozenset[int]:
        return self.store.innate

    @property
    def capacity(self) -> int | None:
        return self.store.capacity

    @property
    def memory(self) -> EphemeralMemory:
        return self.store.memory

    @property
    def handlers(self) -> dict[int, py_trees.behaviour.Behaviour]:
        return self.store.handlers

    @property
    def strings(self) -> dict[int, str]:
        return self.store.strings

    @property
    def counts(self) -> dict[str, int]:
        return self.store.counts

    @property
    def known(self) -> set[int]:
        return self.ctx.known

    @property
    def queries(self) -> dict[int, OpenQuery]:
        return self.book.queries

    @property
    def sighted(self) -> set[int]:
        return self.book.sighted

    @property
    def late_answers(self) -> int:
        return self.book.late_answers

    @property
    def repeats_sent(self) -> int:
        return self.book.repeats_sent

    def innate_subtree(self, colour: int) -> Node:
        return self.store.innate_subtree(colour)

    def learned_mask(self) -> int:
        return self.store.learned_mask()

    def innate_mask(self) -> int:
        return self.store.innate_mask()

    def state(self, step: int, event: str, colour: int = NO_COLOUR, reason: str = "") -> KnowledgeState:
        return self.store.state(step, event, colour, reason)
