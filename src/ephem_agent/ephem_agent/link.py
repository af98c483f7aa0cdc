"""A lossy, delaying radio between robots, deterministic per seed.

Fault injection for the robustness study (docs/robustness.md): each robot
drops a fraction ``loss`` of the knowledge messages it hears and holds back
a fraction ``delay`` for 1..``max_delay`` extra steps. Whether a message is
dropped or delayed is a pure function of the receiving robot's seed, the
sender, the step and the sender's sequence number, so both backends, which hand the
brain the same messages, lose exactly the same ones.
"""

from __future__ import annotations

import zlib

from ephem_core.messages import KnowledgeMessage, sender_of

_MASK = (1 << 64) - 1


def _mix(value: int) -> int:
    """splitmix64's finaliser: a well-spread 64-bit hash of a 64-bit value."""
    value = (value + 0x9E3779B97F4A7C15) & _MASK
    value = ((value ^ (value >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    value = ((value ^ (value >> 27)) * 0x94D049BB133111EB) & _MASK
    return value ^ (value >> 31)


class LossyLink:
    def __init__(self, seed: int, loss: float, delay: float, max_delay: int):
        self.seed = seed & _MASK
        self.loss = loss
        self.delay = delay
        self.max_delay = max_delay
        self.held: dict[int, list[KnowledgeMessage]] = {}
        self.dropped = 0
        self.delayed = 0

    def _uniform(self, message: KnowledgeMessage) -> tuple[float, float]:
        # The step is part of the key: seq alone repeats from step to step.
        key = zlib.crc32(f"{sender_of(message)}:{message.step}:{message.seq}".encode()) ^ self.seed
        first = _mix(key)
        second = _mix(first)
        return first / 2.0**64, second / 2.0**64

    def deliver(self, step: int, heard: list[KnowledgeMessage]) -> list[KnowledgeMessage]:
        """What actually reaches the robot at ``step`` out of what it heard."""
        arrived = self.held.pop(step, [])
        for message in heard:
            u, v = self._uniform(message)
            if u < self.loss:
                self.dropped += 1
            elif u < self.loss + self.delay:
                self.delayed += 1
                self.held.setdefault(step + 1 + int(v * self.max_delay), []).append(message)
            else:
                arrived.append(message)
        return arrived
