"""What a bag's bytes were when it was written: a digest per topic, and CRCs on the mcap chunks.

The writer adds every serialised message to its topic's digest and stores the digests, with the
message counts, in the bag's ``custom_data`` (``ephem.digests``) when it closes; the reader computes
them again from the bytes it reads and names every topic whose bytes changed. A topic's digest is the
sum, modulo 2**256, of its messages' SHA-256: it does not depend on the order a reader returns the
messages in (rosbags orders them by time stamp, and many share one), while any changed, added or
removed message changes it. It says whether the bytes changed, not who changed them: a bag is a
file its owner can rewrite, digests included (docs/robustness.md, threat model).

rosbags writes each mcap chunk with a CRC of 0, which the format allows and which means "not
computed"; ``with_chunk_crcs`` makes its writer fill in the CRC-32 of every chunk, which rosbags'
reader (and any mcap reader) then checks. rosbags has no option for it, hence the patch below.
"""

from __future__ import annotations

import hashlib
import json
import struct
from binascii import crc32
from collections.abc import Mapping
from typing import Any

__all__ = ["TopicDigests", "with_chunk_crcs"]

MODULUS = 2**256
# A chunk record: opcode (1 byte), record length (8), message start and end time (8 + 8),
# uncompressed size (8), then the uncompressed data's CRC-32 (4): https://mcap.dev/spec#chunk-op0x06
CHUNK_CRC_OFFSET = 1 + 8 + 8 + 8 + 8


class TopicDigests:
    """Per topic: how many messages, and the sum of their SHA-256 (as an int, modulo 2**256)."""

    def __init__(self) -> None:
        self.counts: dict[str, int] = {}
        self.sums: dict[str, int] = {}

    def add(self, topic: str, data: bytes | memoryview) -> None:
        value = int.from_bytes(hashlib.sha256(data).digest(), "big")
        self.sums[topic] = (self.sums.get(topic, 0) + value) % MODULUS
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def to_json(self) -> str:
        return json.dumps({topic: {"messages": self.counts[topic], "sha256_sum": f"{self.sums[topic]:064x}"}
                           for topic in sorted(self.counts)}, sort_keys=True)

    def changed_topics(self, recorded: Mapping[str, Any]) -> list[str]:
        """The topics whose bytes differ from the ``recorded`` digests (a decoded ``ephem.digests``),
        each with what differs; topics the recorder never wrote count as changed too."""
        out = []
        for topic in sorted(set(recorded) | set(self.counts)):
            entry = recorded.get(topic)
            if not isinstance(entry, Mapping):
                out.append(f"{topic} (not written by the recorder)")
                continue
            count = self.counts.get(topic, 0)
            if entry.get("messages") != count:
                out.append(f"{topic} ({count} messages, {entry.get('messages')} written)")
            elif entry.get("sha256_sum") != f"{self.sums.get(topic, 0):064x}":
                out.append(f"{topic} (bytes changed)")
        return out


def with_chunk_crcs(storage: Any) -> None:
    """Make a rosbags ``McapWriter`` write the CRC-32 of each chunk's data (it writes 0)."""
    close_chunk = storage.close_chunk

    def close_chunk_with_crc() -> None:
        crc = crc32(storage.chunk.bio.getvalue())
        start = storage.bio.tell()
        close_chunk()
        end = storage.bio.tell()
        storage.bio.seek(start + CHUNK_CRC_OFFSET)
        storage.bio.write(struct.pack("<I", crc))
        storage.bio.seek(end)

    storage.close_chunk = close_chunk_with_crc
