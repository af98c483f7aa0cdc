"""Which of a step's knowledge messages each robot can hear: a cut that scales, not a rule of its own.

The in-process engine and an agents process's host both hand their brains a
step's messages through :class:`RangeBus`, so both cut the same way.
"""

from __future__ import annotations

import itertools

import numpy as np

from ephem_core.config.brain import BrainConfig
from ephem_core.messages import KnowledgeMessage, Observation
from ephem_core.neighbours import query_radius

__all__ = ["RangeBus"]


class RangeBus:
    """Which of a step's messages each robot can hear: a cut that scales, not a rule of its own.

    Every brain applies the communication-range rule itself, and a message
    out of its range has no effect at all on it. So handing each brain only
    the messages from senders within range, found with a uniform grid
    (``ephem_core.neighbours``), changes nothing, and turns
    N brains x M messages into N x (messages nearby). The cut is a hair
    wider than the range, so that rounding can never drop a message the
    brain's own check would keep. With delayed links it is off: a delayed
    message is judged by the range at its delivery, not at its sending.
    ``inbox`` is in canonical order, and so is every list handed out.
    """

    MARGIN = 1e-9

    def __init__(self, brain: BrainConfig):
        self.radius = brain.comm_range * (1.0 + self.MARGIN)
        self.enabled = brain.link_delay == 0.0

    def heard_by(self, observations: list[Observation], inbox: list[KnowledgeMessage]) -> list[list[KnowledgeMessage]]:
        if not inbox or not self.enabled or len(inbox) * len(observations) < 2000:
            return [inbox] * len(observations)
        near = query_radius(
            np.fromiter((o.x for o in observations), float, len(observations)),
            np.fromiter((o.y for o in observations), float, len(observations)),
            np.fromiter((m.x for m in inbox), float, len(inbox)),
            np.fromiter((m.y for m in inbox), float, len(inbox)),
            self.radius,
        )
        offsets, items = near.offsets.tolist(), near.item.tolist()
        # Keep the canonical order of the inbox: indices ascending.
        return [[inbox[j] for j in sorted(items[a:b])] for a, b in itertools.pairwise(offsets)]
