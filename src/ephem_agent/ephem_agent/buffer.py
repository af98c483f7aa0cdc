"""The eavesdrop buffer of the ``ebu`` learning mode: overheard subtrees kept for later.

Pure bookkeeping, no py_trees. A robot in ``ebu`` mode that overhears an
answer to another robot's query, for a colour it does not know, offers the
subtree to this buffer. When it later meets a target of that colour it takes
the subtree out and grafts it without asking (buffered learning).

Rules (KT-BT's "Buffer Duration (EBU Only)" and "Buffer Size (EBU Only)"):
- One entry per colour. A colour already buffered keeps its first entry (a
  second copy of the same answer would add nothing, and keeping the first
  makes expiry depend only on when the colour was first overheard).
- An entry older than ``duration`` iterations expires at the next check
  (every ``check_period`` iterations), as learned subtrees do in memory.
  ``None`` is no limit.
- At most ``size`` entries (``None``: no limit). A new entry when full is
  handled by the memory's eviction policy: ``oldest`` and ``lru`` evict the
  entry heard first (buffered entries are never used, so least recently used
  is the oldest), ``reject`` refuses the newcomer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ephem_agent.subtree import Node


@dataclass(slots=True)
class BufferedSubtree:
    colour: int
    node: Node  # the parsed, validated subtree
    heard_at: int  # iteration it was overheard


@dataclass(slots=True)
class BufferOffer:
    stored: bool
    evicted: int | None = None  # colour evicted to make room, if any


@dataclass(slots=True)
class OverheardBuffer:
    duration: int | None
    size: int | None
    policy: str = "oldest"
    check_period: int = 100
    entries: dict[int, BufferedSubtree] = field(default_factory=dict)

    @property
    def mask(self) -> int:
        return sum(1 << c for c in self.entries)

    def __contains__(self, colour: int) -> bool:
        return colour in self.entries

    def __len__(self) -> int:
        return len(self.entries)

    def decide(self, colour: int) -> BufferOffer:
        """Whether an overheard subtree for ``colour`` may be kept, and which entry to evict first."""
        if colour in self.entries:
            return BufferOffer(False)
        if self.size is None or len(self.entries) < self.size:
            return BufferOffer(True)
        if self.policy == "reject" or not self.entries:
            return BufferOffer(False)
        return BufferOffer(True, min(self.entries.values(), key=lambda e: (e.heard_at, e.colour)).colour)

    def put(self, colour: int, node: Node, step: int) -> None:
        self.entries[colour] = BufferedSubtree(colour, node, step)

    def take(self, colour: int) -> BufferedSubtree | None:
        """Remove and return the entry for ``colour`` (None if there is none)."""
        return self.entries.pop(colour, None)

    def expired(self, step: int) -> list[int]:
        """At a check step, remove and return (in colour order) the entries older than ``duration``."""
        if self.duration is None or step % self.check_period != 0:
            return []
        old = sorted(c for c, e in self.entries.items() if step - e.heard_at > self.duration)
        for colour in old:
            del self.entries[colour]
        return old
