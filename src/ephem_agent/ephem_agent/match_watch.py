"""Start-up's repair of a match that DDS lost on one side (plain Python, no rclpy).

Fast DDS (the wheels' 2.14) now and then leaves one of the 2 N^2 knowledge
pairs matched on the reader's side only: at N = 200 one robot's query
writer stayed at 200 of 201 readers for the whole 160 s start-up timeout
while every reader had matched it and every other writer of the process
had its 201 (about 1 start-up in 8; issue 14, docs/performance.md,
"Start-up"). Nothing retries such a match, so the swarm never starts.

Every endpoint of one kind in one process (all robots' query writers, all
their response readers, ...) sees the same remote endpoints, so its match
count converges to the same number. A robot's endpoint that stays below the
process's highest count of its kind, unchanged, for ``stall`` seconds while
the robot is still short of what it needs is stuck: the robot recreates it,
which announces it afresh and rematches it from scratch. Nothing has been
published before step 0, so nothing is lost. A stuck endpoint is recreated at
most ``retries`` times; a count no recreation can raise (a reader that is
not there) is then left to the start-up timeout, which names it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping

__all__ = ["MatchWatch", "stall_seconds"]

RETRIES = 2


def stall_seconds(robots: int) -> float:
    """How long a lagging, unchanged count is taken for progress still to come: longer for larger swarms,
    whose matching takes minutes (a count then changes in bursts)."""
    return max(15.0, 0.05 * robots)


class MatchWatch:
    """Shared by the robots of one process (like the recorder gate): one view of what each kind reached."""

    def __init__(self, stall: float, retries: int = RETRIES, clock: Callable[[], float] = time.monotonic):
        self.stall = stall
        self.retries = retries
        self.clock = clock
        self.best: dict[str, int] = {}  # kind -> the highest count any robot of the process reported
        self.lagging: dict[tuple[str, str], tuple[int, float]] = {}  # (robot, kind) -> (count, since)
        self.recreated: dict[tuple[str, str], int] = {}

    def stuck(self, robot: str, counts: Mapping[str, tuple[int, int]]) -> list[str]:
        """The kinds of ``robot``'s endpoints to recreate now; ``counts``: kind -> (matched, needed)."""
        now = self.clock()
        for kind, (have, _) in counts.items():
            self.best[kind] = max(self.best.get(kind, 0), have)
        out = []
        for kind, (have, need) in counts.items():
            key = (robot, kind)
            if have >= need or have >= self.best[kind]:
                self.lagging.pop(key, None)
                continue
            count, since = self.lagging.get(key, (have, now))
            if count != have:  # still moving: progress, not a lost match
                count, since = have, now
            self.lagging[key] = (count, since)
            if now - since >= self.stall and self.recreated.get(key, 0) < self.retries:
                self.recreated[key] = self.recreated.get(key, 0) + 1
                self.lagging.pop(key)
                out.append(kind)
        return out
