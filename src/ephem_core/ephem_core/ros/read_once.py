"""Check and read a message once per process, however many of its nodes subscribe to it.

Every robot node has its own subscriptions on ``/knowledge/query`` and
``/knowledge/response`` (issue 14), so one message published there reaches
every robot of an agents process as the same raw bytes, N times. The
verdict on those bytes (size, authentication code, CDR) and the message
they read as depend on nothing but the bytes, the topic, the trial key and
the size limit, so they are computed for the first delivery and kept for
the others: N code checks and N deserialisations per message become one.

Every delivery still gets the verdict (a refusal is counted by every robot
that received it, as before), and nothing is trusted before its bytes were
checked: the cache is keyed by the exact bytes, and an entry exists only
once they were checked. The cache holds the last :data:`KEEP` distinct
messages of a topic (a flood of distinct forgeries cannot grow it); a
message whose entry is gone is checked again, never trusted unchecked.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.serialization import deserialize_message

from ephem_core.trial_key import UNREADABLE, problem

__all__ = ["KEEP", "Reader", "reader"]

# Distinct messages kept per topic. The N deliveries of one message follow each other closely (one
# process's executor takes them back to back), and a busy step at N = 200 has a few dozen messages.
KEEP = 256

Verdict = tuple[str, Any]  # (refusal reason or "", the message read from the bytes, or None)


class Reader:
    """The verdict on raw bytes of one topic, for one key, size limit and reading: computed once per bytes."""

    def __init__(self, key: bytes | None, topic: bytes, msg_type: Any, max_size: int | None,
                 read: Callable[[Any], Any] | None = None):
        self.key = key
        self.topic = topic
        self.msg_type = msg_type
        self.max_size = max_size
        self.read = read
        self.verdicts: dict[bytes, Verdict] = {}
        self.checks = 0  # bytes checked (misses): what a bench compares with deliveries

    def verdict(self, data: bytes) -> Verdict:
        known = self.verdicts.get(data)
        if known is not None:
            return known
        self.checks += 1
        reason = problem(self.key, self.topic, data, self.max_size)
        message = None
        if not reason:
            try:
                message = deserialize_message(data, self.msg_type)
            except Exception:  # noqa: BLE001  rclpy raises several types for bad CDR
                reason = UNREADABLE
            else:
                if self.read is not None:
                    message = self.read(message)
        verdicts = self.verdicts
        if len(verdicts) >= KEEP:
            del verdicts[next(iter(verdicts))]  # the oldest (dicts keep insertion order)
        verdicts[data] = (reason, message)
        return reason, message


_readers: dict[tuple[Any, ...], Reader] = {}


def reader(key: bytes | None, topic: bytes, msg_type: Any, max_size: int | None,
           read: Callable[[Any], Any] | None = None) -> Reader:
    """The process's one :class:`Reader` for these arguments (subscriptions that agree on all of them share it)."""
    ident = (key, topic, msg_type, max_size, read)
    found = _readers.get(ident)
    if found is None:
        found = _readers[ident] = Reader(key, topic, msg_type, max_size, read)
    return found
