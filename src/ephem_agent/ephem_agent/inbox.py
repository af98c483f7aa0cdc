"""An agents process's lockstep inbox: the knowledge messages it heard, by the step they were sent in.

The inbox of step k holds the messages stamped k - 1; the world says how
many each robot sent (``knowledge_sent``), numbered 1..n, so the process
knows when it has them all (docs/lockstep.md). Anything else stamped with
that step (a rogue's, or a robot's that the world gave up waiting for) is
not part of the step, and is refused when the step takes the inbox, as is a
second message with the same sender and sequence number: the host's
readers are reliable, so DDS delivers every message once.
"""

from __future__ import annotations

from ephem_core import validation
from ephem_core.messages import KnowledgeMessage, canonical_order

__all__ = ["Inbox", "NOT_ANNOUNCED", "REPEATED", "STEP_WINDOW"]

# Knowledge messages are kept only for steps this close to the process's own:
# a flood stamped far in the past or future cannot grow the buffer.
STEP_WINDOW = 2
MAX_MESSAGES_PER_STEP = 100_000
REPEATED = "transport: repeated sender and sequence number"
NOT_ANNOUNCED = "transport: not announced for its step (unknown sequence number)"
LATE = "transport: arrived after its step"

Key = tuple[str, int]  # (sender, seq)


class Inbox:
    def __init__(self) -> None:
        self.steps: dict[int, dict[Key, KnowledgeMessage]] = {}

    def held(self, step: int) -> int:
        return len(self.steps.get(step, ()))

    def add(self, message: KnowledgeMessage, sender: str, collecting: int) -> str:
        """Hold ``message``: "" when held, else the reason it is refused.

        ``collecting``: the step whose inbox the process collects (-1 before its first observation).
        """
        problem = validation.knowledge_window(message.step, collecting)
        if problem:
            return problem
        steps = self.steps
        if message.step not in steps and len(steps) > 2 * STEP_WINDOW:
            del steps[min(steps)]  # before the first observation: keep the newest steps only
        bucket = steps.setdefault(message.step, {})
        key = (sender, message.seq)
        if key in bucket:
            return REPEATED
        if len(bucket) >= MAX_MESSAGES_PER_STEP:
            return "transport: too many messages in one step"
        bucket[key] = message
        return ""

    def announced(self, step: int, sent: list[int], names: dict[str, int]) -> int:
        """How many of the messages of ``step`` the world announced (``sent`` per robot index) are held."""
        return len(_announced(self.steps.get(step, {}), sent, names))

    def take(self, step: int, sent: list[int], names: dict[str, int]
             ) -> tuple[list[KnowledgeMessage], list[tuple[str, int]]]:
        """Empty the inbox up to ``step``: (its announced messages in canonical order, the refusals as (reason, count)).

        Sorted here, once for every robot of the process (each brain is told so): sorting the same
        messages again in each of 50 brains was a sixth of an agents process's time (cProfile, N = 50).
        """
        refusals: list[tuple[str, int]] = []
        bucket = self.steps.get(step, {})
        announced = _announced(bucket, sent, names)
        if len(bucket) > len(announced):
            refusals.append((NOT_ANNOUNCED, len(bucket) - len(announced)))
        for old in [s for s in self.steps if s <= step]:
            if old < step:  # arrived after its step had been taken
                refusals.append((LATE, len(self.steps[old])))
            del self.steps[old]
        return canonical_order(list(announced.values())), refusals


def _announced(bucket: dict[Key, KnowledgeMessage], sent: list[int], names: dict[str, int]
               ) -> dict[Key, KnowledgeMessage]:
    """The messages of ``bucket`` the world announced: robot i's numbered 1..sent[i]."""
    out = {}
    for key, message in bucket.items():
        i = names[key[0]]
        if i < len(sent) and 1 <= key[1] <= sent[i]:
            out[key] = message
    return out
