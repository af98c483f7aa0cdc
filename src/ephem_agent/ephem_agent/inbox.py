"""A robot node's lockstep inbox: the knowledge messages it heard, by the step they were sent in.

The inbox of step k holds the messages stamped k - 1; the world says how
many each robot sent (``knowledge_sent``), numbered 1..n, so the robot
knows when it has them all (docs/lockstep.md). Anything else stamped with
that step (a rogue's, or a robot's that the world gave up waiting for) is
not part of the step, and is refused when the step takes the inbox.

Copies. A robot's knowledge readers are best-effort (ephem_core.ros.qos),
and a robot whose world stands still sends its last messages again
(:mod:`ephem_agent.resend`): a message can arrive more than once. A copy,
byte for byte the message already held (or already given to the brain in
the last step), changes nothing and is dropped without a refusal when it is
one of the step's announced messages. A copy of a message that is not
(a rogue repeating its own) is refused as a repeat when its step is taken,
as is a second message with the same sender and sequence number that is
not the same message.
"""

from __future__ import annotations

from ephem_core import validation
from ephem_core.messages import KnowledgeMessage

__all__ = ["Inbox", "REPEATED", "STEP_WINDOW"]

# Knowledge messages are kept only for steps this close to the robot's own:
# a flood stamped far in the past or future cannot grow the buffer.
STEP_WINDOW = 2
MAX_MESSAGES_PER_STEP = 100_000
REPEATED = "transport: repeated sender and sequence number"
NOT_ANNOUNCED = "transport: not announced for its step (unknown sequence number)"

Key = tuple[str, int]  # (sender, seq)
# Steps taken whose announced messages are remembered: a copy sent while the world stood still can
# arrive after the world moved on and this robot took a step or two more.
USED_STEPS = 3


class Inbox:
    def __init__(self) -> None:
        self.steps: dict[int, dict[Key, KnowledgeMessage]] = {}
        self.copies: dict[int, dict[Key, int]] = {}  # per step: copies of a held message that arrived again
        # The announced messages of the last USED_STEPS steps taken, by step stamped: a copy of one of
        # them that arrives late (sent again for a robot still waiting) is not a message out of its window.
        self.used: dict[int, dict[Key, KnowledgeMessage]] = {}

    def held(self, step: int) -> int:
        return len(self.steps.get(step, ()))

    def add(self, message: KnowledgeMessage, sender: str, collecting: int) -> str:
        """Hold ``message``: "" when held (or a harmless copy), else the reason it is refused.

        ``collecting``: the step whose inbox the robot collects (-1 before its first observation).
        """
        key = (sender, message.seq)
        problem = validation.knowledge_window(message.step, collecting)
        if problem:
            used = self.used.get(message.step)
            if used is not None and used.get(key) == message:
                return ""  # a copy of a message this robot already used
            return problem
        steps = self.steps
        if message.step not in steps and len(steps) > 2 * STEP_WINDOW:
            del steps[min(steps)]  # before the first observation: keep the newest steps only
        bucket = steps.setdefault(message.step, {})
        held = bucket.get(key)
        if held is not None:
            if held != message:
                return REPEATED
            copies = self.copies.setdefault(message.step, {})
            copies[key] = copies.get(key, 0) + 1
            return ""
        if len(bucket) >= MAX_MESSAGES_PER_STEP:
            return "transport: too many messages in one step"
        bucket[key] = message
        return ""

    def announced(self, step: int, sent: list[int], names: dict[str, int]) -> tuple[list[KnowledgeMessage], int]:
        """The messages of ``step`` the world announced (``sent`` per robot index), and how many others."""
        bucket = self.steps.get(step, {})
        announced = _announced(bucket, sent, names)
        return list(announced.values()), len(bucket) - len(announced)

    def take(self, step: int, sent: list[int], names: dict[str, int]
             ) -> tuple[list[KnowledgeMessage], list[tuple[str, int]]]:
        """Empty the inbox up to ``step``: (its announced messages, the refusals as (reason, count))."""
        refusals: list[tuple[str, int]] = []
        bucket = self.steps.get(step, {})
        announced = _announced(bucket, sent, names)
        if len(bucket) > len(announced):
            refusals.append((NOT_ANNOUNCED, len(bucket) - len(announced)))
        copies = self.copies.get(step)
        if copies:
            unannounced = sum(n for key, n in copies.items() if key not in announced)
            if unannounced:
                refusals.append((REPEATED, unannounced))
        if announced:
            self.used[step] = announced
        for old in [s for s in self.used if s <= step - USED_STEPS]:
            del self.used[old]
        for old in [s for s in self.steps if s <= step]:
            if old < step:  # arrived after its step had been taken
                refusals.append(("transport: arrived after its step", len(self.steps[old])))
            del self.steps[old]
        for old in [s for s in self.copies if s <= step]:
            del self.copies[old]
        return list(announced.values()), refusals


def _announced(bucket: dict[Key, KnowledgeMessage], sent: list[int], names: dict[str, int]
               ) -> dict[Key, KnowledgeMessage]:
    """The messages of ``bucket`` the world announced: robot i's numbered 1..sent[i]."""
    out = {}
    for key, message in bucket.items():
        i = names[key[0]]
        if i < len(sent) and 1 <= key[1] <= sent[i]:
            out[key] = message
    return out
