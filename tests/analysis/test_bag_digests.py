"""Bags say when their bytes changed (issue 27, item 2): chunk CRCs, and a digest per topic.

The attack: DELIVERY events edited in place (the same size), which read as a clean trial with fewer
targets; here any event that is not a COLLISION is turned into one (the short demo trial may hold
no delivery yet). A changed mcap chunk now fails its CRC; one whose CRC was written again to
match, or a changed sqlite3 row, no longer matches its topic's digest, and the bag is marked.
"""

from __future__ import annotations

import shutil
import sqlite3
import struct
from binascii import crc32
from pathlib import Path

import pytest

from ephem_analysis.bags import read_bag
from ephem_analysis.bags.digest import CHUNK_CRC_OFFSET, TopicDigests
from ephem_core.errors import BagError

EVENTS = "/world/events"
KIND = 4 + 16 + 4  # CDR header, mac[16], step: then WorldEvent.kind
COLLISION = 3


def event_rows(db: Path) -> list[tuple[int, bytes]]:
    with sqlite3.connect(db) as conn:
        (topic_id,) = conn.execute("SELECT id FROM topics WHERE name = ?", (EVENTS,)).fetchone()
        rows = conn.execute("SELECT id, data FROM messages WHERE topic_id = ? ORDER BY id", (topic_id,)).fetchall()
    return [(row_id, bytes(data)) for row_id, data in rows if data[KIND] != COLLISION]


def as_collision(data: bytes) -> bytes:
    return data[:KIND] + bytes([COLLISION]) + data[KIND + 1:]


def copy_bag(bag: Path, tmp_path: Path) -> Path:
    target = tmp_path / bag.name
    shutil.copytree(bag, target)
    return target


def rewrite_chunk_crcs(mcap: Path) -> None:
    """What an editor who knows the format does after changing bytes: every chunk's CRC made to match."""
    data = bytearray(mcap.read_bytes())
    offset = 8  # the magic
    while offset < len(data) and data[offset] != 0x0F:  # up to the footer
        opcode, length = data[offset], struct.unpack_from("<Q", data, offset + 1)[0]
        if opcode == 0x06:
            body = offset + 9
            name_length = struct.unpack_from("<I", data, body + 28)[0]
            records = body + 32 + name_length + 8
            size = struct.unpack_from("<Q", data, body + 16)[0]
            struct.pack_into("<I", data, offset + CHUNK_CRC_OFFSET, crc32(data[records:records + size]))
        offset += 9 + length
    mcap.write_bytes(bytes(data))


def test_a_bag_as_written_matches_its_digests(demo_bags):
    for bag in demo_bags[2].values():
        result = read_bag(bag)
        assert result.clean, result.verdict
        assert not any(reason.startswith("edited") for reason in result.verdict.reasons)


def test_edited_rows_of_a_sqlite3_bag_mark_it(demo_bags, tmp_path):
    bag = copy_bag(demo_bags[2]["sqlite3"], tmp_path)
    db = next(bag.glob("*.db3"))
    deliveries = event_rows(db)[:3]
    assert deliveries
    with sqlite3.connect(db) as conn:
        for row_id, data in deliveries:
            conn.execute("UPDATE messages SET data = ? WHERE id = ?", (as_collision(data), row_id))
    result = read_bag(bag)
    assert not result.clean
    assert not result.complete
    assert result.verdict.perturbed
    assert result.verdict.reasons[0] == ("edited: the bytes of 1 topic(s) differ from what was recorded: "
                                         f"{EVENTS} (bytes changed)"), result.verdict


def test_an_edited_mcap_chunk_fails_its_crc(demo_bags, tmp_path):
    bag = copy_bag(demo_bags[2]["mcap"], tmp_path)
    mcap = next(bag.glob("*.mcap"))
    original = mcap.read_bytes()
    edited = original
    for _, data in event_rows(next(demo_bags[2]["sqlite3"].glob("*.db3")))[:3]:
        assert data in edited  # uncompressed chunks: the message's bytes as written
        edited = edited.replace(data, as_collision(data), 1)
    assert len(edited) == len(original)
    assert edited != original
    mcap.write_bytes(edited)
    with pytest.raises(BagError, match="checksum"):
        read_bag(bag)
    # The CRCs written again to match: the digest of /world/events still tells.
    rewrite_chunk_crcs(mcap)
    result = read_bag(bag)
    assert not result.clean, result.verdict
    assert result.verdict.reasons[0].endswith(f"{EVENTS} (bytes changed)"), result.verdict


def test_digests_ignore_the_order_and_see_any_change():
    first, second, changed = TopicDigests(), TopicDigests(), TopicDigests()
    for digest, messages in ((first, [b"a", b"b", b"c"]), (second, [b"c", b"a", b"b"]), (changed, [b"a", b"b"])):
        for message in messages:
            digest.add("/t", message)
    import json

    recorded = json.loads(first.to_json())
    assert second.changed_topics(recorded) == []
    assert changed.changed_topics(recorded) == ["/t (2 messages, 3 written)"]
    changed.add("/t", b"d")
    assert changed.changed_topics(recorded) == ["/t (bytes changed)"]
    assert first.changed_topics({}) == ["/t (not written by the recorder)"]


def test_bag_metadata_names_jazzy(demo_bags):
    import yaml

    for bag in demo_bags[2].values():
        meta = yaml.safe_load((bag / "metadata.yaml").read_text(encoding="utf-8"))
        assert meta["rosbag2_bagfile_information"]["ros_distro"] == "jazzy"
