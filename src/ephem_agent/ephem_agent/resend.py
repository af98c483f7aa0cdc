"""A robot's repair of lost knowledge deliveries: its last messages sent again while the world stands still.

A robot's knowledge readers are best-effort (ephem_core.ros.qos: reliable
pairs between every two robots are most of a large swarm's start-up). A
lost delivery leaves its robot short of a message the world announced, so
that robot does not step, sends no command, and the world waits for it:
every other robot then sees no new step. So a robot that has had no new
observation for a while (:attr:`Resender.wait`: a few typical steps, at
least ``RESEND_AFTER``) publishes again the knowledge messages of its last
two steps, the only ones anyone can still be waiting for, and again after
twice as long, until the world moves on. A copy is the message byte for
byte (the same ROS message, signed again with the same key), which the
receivers' inbox drops (ephem_agent.inbox) and the recorder writes once.

Only a robot whose messages were lost to someone can end the wait, and
every robot resends, so no one needs to know who lost what: the price is a
few copies in a step that stood still anyway. The barrier timeout stays
the last resort (the trial is then perturbed, and says so).
"""

from __future__ import annotations

import os
from typing import Any

from ephem_core.errors import ConfigError

__all__ = ["DROP_ENV", "Resender", "RESEND_AFTER", "RESEND_MAX", "drop_fraction"]

RESEND_AFTER = 0.25  # s without a new step before the first copies
RESEND_MAX = 2.0  # s: the longest wait, between rounds of copies too
TYPICAL_STEPS = 4  # the wait is at least this many typical steps (a large swarm's steps are long)


class Resender:
    def __init__(self, now: float) -> None:
        self.sent: dict[int, list[tuple[Any, Any]]] = {}  # step stamped -> [(publisher, ROS message)]
        self.last_change = now  # the last new step, or the last round of copies
        self.typical = 0.0  # seconds between two steps (a moving average), 0 before the second step
        self.steps = 0
        self.wait = RESEND_MAX
        self.rounds = 0  # rounds of copies sent (logged by the node)

    def observed(self, step: int, now: float) -> None:
        """A new step began: the wait starts again, and messages no one can wait for any longer go."""
        if self.steps:
            interval = now - self.last_change
            self.typical = interval if self.steps == 1 else 0.9 * self.typical + 0.1 * interval
        self.steps += 1
        self.last_change = now
        self.wait = min(RESEND_MAX, max(RESEND_AFTER, TYPICAL_STEPS * self.typical))
        for old in [s for s in self.sent if s < step - 1]:
            del self.sent[old]

    def published(self, step: int, publisher: Any, message: Any) -> None:
        self.sent.setdefault(step, []).append((publisher, message))

    def due(self, now: float) -> bool:
        return bool(self.sent) and now - self.last_change > self.wait

    def resend(self, now: float) -> int:
        """Publish the kept messages again; how many."""
        count = 0
        for step in sorted(self.sent):
            for publisher, message in self.sent[step]:
                publisher.publish(message)
                count += 1
        self.rounds += 1
        self.last_change = now
        self.wait = min(RESEND_MAX, 2 * self.wait)
        return count


# Fault injection for the repair's test (docs/robustness.md): drop this fraction of the knowledge
# deliveries, copies included, as a lossy network would.
DROP_ENV = "EPHEM_DROP_KNOWLEDGE"


def drop_fraction() -> float:
    """``EPHEM_DROP_KNOWLEDGE`` as a fraction in [0, 1) (0 when unset)."""
    text = os.environ.get(DROP_ENV, "").strip()
    try:
        value = float(text) if text else 0.0
    except ValueError:
        value = -1.0
    if not 0.0 <= value < 1.0:
        raise ConfigError(f"{DROP_ENV}: a fraction of deliveries to drop, 0 <= f < 1, got {text[:40]!r}")
    return value
