"""Signed publishers and checked raw subscriptions: the trial key on the wire (ephem_core.trial_key).

A publisher serialises the message (its ``mac`` zero), patches the code in
and publishes the bytes (rclpy publishes serialised bytes as they are); a
subscription takes raw bytes, refuses them by size, then by code, and only
then deserialises, so a forged or oversized message never becomes a Python
object. Without a key, messages are published as they are and only the
size is checked.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable
from typing import Any

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.subscription import Subscription

from ephem_core.trial_key import BAD_MAC, KEY_ENV, MAC_END, MAC_START, UNREADABLE, ZERO_MAC, padded, problem, sign
from ephem_core.validation import MAX_SUBTREE
from ephem_interfaces import msg as ros

__all__ = ["SignedPublisher", "checked_subscription", "key_mismatch", "knowledge_size_limits"]

# Messages this process refused by their code, by what the code was: the code of another key, or none
# (zeros: a process started without the trial key). Named in a start-up failure line (key_mismatch):
# processes of one trial started by hand with different keys otherwise only time out.
OTHER_KEY = "signed with another trial key"
NO_KEY = "without a trial key"
REFUSED_CODES: Counter[str] = Counter()


def key_mismatch() -> str:
    """``"; another trial key is in use on this domain (N messages) ..."`` for a failure line, or ""."""
    if not REFUSED_CODES:
        return ""
    heard = ", ".join(f"{n} message(s) {what}" for what, n in sorted(REFUSED_CODES.items()))
    return (f"; another trial key is in use on this domain ({heard}): every process of one trial needs "
            f"the same ${KEY_ENV}")


def knowledge_size_limits(robot_names: Iterable[str], subtree_chars: int = MAX_SUBTREE) -> tuple[int, int]:
    """(query, response): the serialised size of the largest genuine one (issue 15, item 11).

    The longest robot name as asker and responder, and a subtree of the
    codec's limit (ASCII: a canonical subtree string is): anything larger
    is refused before it is deserialised (a 1 MB string never becomes a
    Python object). CDR's fixed fields and padding come from rclpy itself.
    """
    longest = max(robot_names, key=len)
    query = ros.KnowledgeQuery(asker=longest)
    response = ros.KnowledgeResponse(responder=longest, asker=longest, subtree="x" * subtree_chars)
    return len(padded(serialize_message(query))), len(padded(serialize_message(response)))  # as on the wire


class SignedPublisher:
    """A publisher that signs what it publishes (with a key), or publishes the message as is (without).

    Anything else (``get_subscription_count``, ``wait_for_all_acked``, ...)
    is the wrapped publisher's.
    """

    def __init__(self, publisher: Publisher, key: bytes | None):
        self.publisher = publisher
        self.key = key
        self.topic = publisher.topic_name.encode()  # resolved: the same on both ends of the trial

    def publish(self, message: Any) -> None:
        if self.key is None:
            self.publisher.publish(message)
        else:
            self.publisher.publish(sign(self.key, self.topic, serialize_message(message)))

    def __getattr__(self, name: str) -> Any:
        return getattr(self.publisher, name)


def checked_subscription(node: Node, msg_type: Any, topic: str, callback: Callable[[Any], None],
                         qos_profile: QoSProfile, key: bytes | None, refuse: Callable[[str], None],
                         max_size: int | None = None,
                         event_callbacks: SubscriptionEventCallbacks | None = None,
                         screen: Callable[[bytes], str] | None = None) -> Subscription:
    """Subscribe to raw bytes: screen, size, code (with a key), then deserialise and hand ``callback`` the message.

    ``refuse(reason)`` gets every refusal, before anything is deserialised.
    ``screen(data)``: a cheaper first look than the code's, the reason to refuse or "" (a host's
    replay check, which reads a batch's step from its bytes).
    """
    names: dict[str, bytes] = {}

    def on_raw(data: bytes) -> None:
        reason = screen(data) if screen is not None else ""
        reason = reason or problem(key, names["topic"], data, max_size)
        if not reason:
            try:
                message = deserialize_message(data, msg_type)
            except Exception:  # noqa: BLE001  rclpy raises several types for bad CDR
                reason = UNREADABLE
        if reason:
            if reason == BAD_MAC:
                REFUSED_CODES[NO_KEY if data[MAC_START:MAC_END] == ZERO_MAC else OTHER_KEY] += 1
            refuse(reason)
            return
        callback(message)

    subscription = node.create_subscription(msg_type, topic, on_raw, qos_profile, raw=True,
                                            event_callbacks=event_callbacks)
    names["topic"] = subscription.topic_name.encode()
    return subscription
