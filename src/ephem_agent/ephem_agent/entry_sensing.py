"""Edge-triggered target sensing: a target is seen when it enters range (KTBT-MECHANISMS.md sections 2, 6).

The reference's target sensor is a trigger sphere: only ``OnTriggerEnter``
sets the sensed target, and a target that enters while sensing is off (the
cooldown, or carrying) resets it to nothing and is ignored until it leaves
and enters again. So a robot re-asks about a target only when it enters
again, or at once after its cooldown if it never left it.

:class:`EntrySensor` keeps that latch from the world's observations (the free
targets in range, nearest first): pure, no py_trees.
"""

from __future__ import annotations

from ephem_core.messages import NO_COLOUR, NO_TARGET, Observation


class EntrySensor:
    """The target one robot latched when it entered range, if any."""

    __slots__ = ("in_view", "latched")

    def __init__(self) -> None:
        self.in_view: set[int] = set()  # target ids in range at the previous step
        self.latched = NO_TARGET

    def update(self, obs: Observation, enabled: bool) -> tuple[int, int]:
        """(latched target id, its colour) after this observation; ``enabled``: sensing is on.

        A latched target that leaves range (or is taken) is let go. Of the
        targets that entered range since the previous step the nearest is
        latched when sensing is on; with sensing off an entry clears the latch.
        """
        ids = obs.target_ids
        now = set(ids)
        if self.latched != NO_TARGET and self.latched not in now:
            self.latched = NO_TARGET
        entered = [t for t in ids if t not in self.in_view]
        if entered:
            self.latched = entered[0] if enabled else NO_TARGET
        self.in_view = now
        if self.latched == NO_TARGET:
            return NO_TARGET, NO_COLOUR
        return self.latched, obs.target_colours[ids.index(self.latched)]
