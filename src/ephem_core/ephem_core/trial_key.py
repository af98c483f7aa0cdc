"""The per-trial key and message authentication code (docs/robustness.md, "Authentication").

Without DDS Security (compiled out of these Fast DDS wheels) and without a
publisher GID in rclpy's ``MessageInfo``, nothing on the wire says who
published a message. So every process of a trial shares one random key
(``swarm`` and ``sweep`` make one per trial and hand it to their children
in the environment variable :data:`KEY_ENV`, hex; never on a command line,
which ``ps`` shows), and every ephem message carries a keyed BLAKE2b of
itself in its first field, ``uint8[16] mac``. In CDR that field sits at a
fixed offset, right after the 4-byte encapsulation header
(:data:`MAC_START`), so a publisher serialises the message with a zero
``mac``, computes the code over the topic name and every byte but the
code's own, patches it in and publishes the bytes; a reader takes the raw
bytes, checks the size, then the code, and only then deserialises.

What it binds: *a member of this trial holding the key* sent this message
on this topic. Not which member: a compromised robot or world process holds
the key too (docs/robustness.md, threat model). Without a key a process runs
unauthenticated: it publishes zero codes and checks none.

The code is hand-written over hashlib (BLAKE2b's keyed mode is a MAC by
design, RFC 7693) rather than a library: the pinned set has none for this,
and it is a dozen lines.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
from collections.abc import Mapping

from ephem_core.errors import ConfigError

__all__ = ["KEY_ENV", "MAC_SIZE", "MAC_START", "MAC_END", "BAD_MAC", "OVERSIZED", "TRUNCATED", "UNREADABLE",
           "new_key", "key_text", "parse_key", "key_from_env", "mac_of", "padded", "sign", "problem"]

KEY_ENV = "EPHEM_TRIAL_KEY"
KEY_BYTES = 32
MAC_SIZE = 16
MAC_START = 4  # the CDR encapsulation header comes first (tests/robustness/test_auth.py checks the offset)
MAC_END = MAC_START + MAC_SIZE
ZERO_MAC = bytes(MAC_SIZE)

# Refusal reasons (counted like every `transport:` reason; docs/robustness.md).
BAD_MAC = "transport: bad or missing authentication code"
OVERSIZED = "transport: message larger than the codec's limit"
TRUNCATED = "transport: message shorter than its header"
UNREADABLE = "transport: message does not deserialise"


def new_key() -> bytes:
    return secrets.token_bytes(KEY_BYTES)


def key_text(key: bytes) -> str:
    return key.hex()


def parse_key(text: str, where: str) -> bytes:
    text = text.strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != KEY_BYTES:
        raise ConfigError(f"{where}: a trial key must be {2 * KEY_BYTES} hex digits")
    return key


def key_from_env(environ: Mapping[str, str] = os.environ) -> bytes | None:
    """The trial's key from :data:`KEY_ENV`, None when it is unset or empty (unauthenticated)."""
    text = environ.get(KEY_ENV, "")
    return parse_key(text, KEY_ENV) if text.strip() else None


def mac_of(key: bytes, topic: bytes, data: bytes | memoryview) -> bytes:
    """The code of a serialised message on ``topic``: over the topic name and every byte but the code's own,
    trailing zero bytes left out.

    A transport may pad a payload with zeros (Fast DDS aligns it to 4 bytes: a
    61-byte query arrives as 64) or not: the code is the same either way. What
    the code then does not cover, zeros added or taken at the end, changes no
    field a reader gets: CDR ignores bytes after the last field, and a payload
    cut short does not deserialise (UNREADABLE).
    """
    view = memoryview(data)
    digest = hashlib.blake2b(topic, digest_size=MAC_SIZE, key=key)
    digest.update(b"\0")  # no topic name holds a NUL: the name's end is unambiguous
    digest.update(view[:MAC_START])
    digest.update(bytes(view[MAC_END:]).rstrip(b"\0"))
    return digest.digest()


def padded(data: bytes) -> bytes:
    """``data`` with zeros up to a multiple of 4 bytes: its size on the wire through Fast DDS (RTPS aligns
    a payload: measured, a 61-byte query arrives as 64 bytes), what a size limit must allow."""
    return data + bytes(-len(data) % 4)


def sign(key: bytes, topic: bytes, data: bytes) -> bytes:
    """``data`` (a serialised message) with its code patched in."""
    return data[:MAC_START] + mac_of(key, topic, data) + data[MAC_END:]


def problem(key: bytes | None, topic: bytes, data: bytes, max_size: int | None = None) -> str:
    """Why raw message bytes are refused ("" when not): size first, then the code (with a key)."""
    if max_size is not None and len(data) > max_size:
        return OVERSIZED
    if len(data) < MAC_END:
        return TRUNCATED
    if key is not None and not hmac.compare_digest(data[MAC_START:MAC_END], mac_of(key, topic, data)):
        return BAD_MAC
    return ""
