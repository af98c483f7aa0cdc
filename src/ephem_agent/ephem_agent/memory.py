"""The ephemeral memory manager: which learned subtrees a robot keeps, and for how long.

Pure bookkeeping, no py_trees: the brain asks it what to graft, prune and
evict, and applies the answers to the tree between ticks. Innate colours are
never in here, so they can never be forgotten.

Rules (BRIEF section 7):
- A learned subtree older than ``duration`` iterations is forgotten at the
  next check (every ``check_period`` iterations); ``duration`` None: never.
- At most ``size`` learned subtrees are held (the brain passes the robot's
  memory size minus its innate colours: the paper's size counts every colour
  known); ``size`` None: no limit. A new one beyond that evicts by
  policy: ``oldest`` (earliest graft), ``lru`` (least recently used), or
  ``reject`` (keep what is held, refuse the new one).
- A subtree in use (its colour is being carried or its branch is RUNNING) is
  never removed mid-task: the removal is deferred and happens at the first
  step it is no longer in use.
- A subtree whose hash is already held is a duplicate and is not grafted.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ephem_core.messages import COLOUR_LETTERS


@dataclass(slots=True)
class LearnedSubtree:
    colour: int
    digest: str  # subtree_hash of the canonical string
    grafted_at: int  # iteration of the graft
    last_used: int  # iteration its condition last held (for lru)
    doomed: str = ""  # "forget" or "evict" once removal is due but deferred


@dataclass(slots=True)
class GraftDecision:
    accept: bool
    evict: int | None = None  # colour to evict first, if any
    reason: str = ""  # why a graft was refused
    duplicate: bool = False  # refused because the colour is known already (innate or held)


@dataclass(slots=True)
class EphemeralMemory:
    duration: int | None  # None: learned subtrees are kept for ever
    size: int | None  # learned subtrees held at most; None: no limit
    policy: str = "oldest"
    check_period: int = 100
    held: dict[int, LearnedSubtree] = field(default_factory=dict)
    deferred: bool = False  # a due removal waits for its task to finish: check every step

    def decide_graft(self, colour: int, digest: str, innate: frozenset[int], in_use: set[int]) -> GraftDecision:
        """Whether a newly received subtree for ``colour`` may be grafted, and what to evict."""
        letter = COLOUR_LETTERS[colour]
        if colour in innate:
            return GraftDecision(False, reason=f"duplicate: {letter} is innate", duplicate=True)
        current = self.held.get(colour)
        if current is not None:
            if current.digest == digest:
                return GraftDecision(False, reason=f"duplicate: {letter} already held", duplicate=True)
            # Another version of a colour already held: keep the one we have.
            return GraftDecision(False, reason=f"duplicate: {letter} already held (other version)", duplicate=True)
        if self.has_room():
            return GraftDecision(True)
        if self.policy == "reject":
            return GraftDecision(False, reason=f"memory full ({self.size}), policy reject")
        candidates = [s for s in self.held.values() if s.colour not in in_use]
        if not candidates:
            return GraftDecision(False, reason=f"memory full ({self.size}), all in use")
        if self.policy == "lru":
            victim = min(candidates, key=lambda s: (s.last_used, s.grafted_at, s.colour))
        else:
            victim = min(candidates, key=lambda s: (s.grafted_at, s.colour))
        return GraftDecision(True, evict=victim.colour)

    def has_room(self) -> bool:
        """Whether one more learned subtree fits without evicting one."""
        return self.size is None or len(self.held) < self.size

    def add(self, colour: int, digest: str, step: int) -> None:
        self.held[colour] = LearnedSubtree(colour, digest, step, step)

    def remove(self, colour: int) -> LearnedSubtree:
        return self.held.pop(colour)

    def touch(self, colour: int, step: int) -> None:
        learned = self.held.get(colour)
        if learned is not None:
            learned.last_used = step

    def due(self, step: int, in_use: set[int]) -> list[tuple[int, str]]:
        """Colours to remove now, as (colour, "forget"), in colour order.

        Expiry is checked every ``check_period`` iterations; a removal that
        had to wait for its task to finish is released at any step.
        """
        if step % self.check_period == 0 and self.duration is not None:
            for learned in self.held.values():
                if not learned.doomed and step - learned.grafted_at > self.duration:
                    learned.doomed = "forget"
        ready = [
            (colour, learned.doomed)
            for colour, learned in sorted(self.held.items())
            if learned.doomed and colour not in in_use
        ]
        self.deferred = any(learned.doomed and colour in in_use for colour, learned in self.held.items())
        return ready
