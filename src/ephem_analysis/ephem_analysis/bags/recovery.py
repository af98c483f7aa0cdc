"""Recover a bag left by a killed writer: :func:`recover_bag` (CLI: ``analyze --recover BAG``).

A killed writer leaves no ``metadata.yaml`` and a storage file without its
end (see :mod:`.writer`). :func:`recover_bag` reads every complete record of
the storage file (mcap: with the ``mcap`` package's :class:`StreamReader`,
which reads records in file order and needs neither summary nor footer;
sqlite3: by opening the ``.db3`` with sqlite, which rolls a hot journal
back), rewrites the messages into a fresh, finalised storage file with the
original connections and the ``custom_data`` saved in ``ephem_partial.yaml``
at open, plus ``ephem.recovered``; the original file is kept as
``<file>.killed``. The result holds every message up to the last flush (and,
for mcap, any later chunk that reached the disk whole).
"""

from __future__ import annotations

import os
import shutil
import sqlite3
import struct
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ephem_core.errors import BagError

from ephem_analysis.bags.types import DEFAULT_DT, typestore
from ephem_analysis.bags.writer import PARTIAL_FILE, storage_plugin

__all__ = ["KILLED_SUFFIX", "RecoveryResult", "is_unfinished", "recover_bag", "scan_mcap", "scan_sqlite",
           "storage_file"]

KILLED_SUFFIX = ".killed"

# (topic, msgtype, msgdef text, qos text) per channel id; messages (channel id, timestamp, data)
Channels = dict[int, tuple[str, str, str, str]]
Messages = list[tuple[int, int, bytes]]


@dataclass
class RecoveryResult:
    path: Path
    recovered: bool  # False: the bag was already complete
    message_count: int
    last_step: int
    backup: Path | None


def storage_file(path: Path) -> Path | None:
    """The bag's storage file (``<name>.mcap`` or ``<name>.db3``), if any."""
    for suffix in (".mcap", ".db3"):
        candidate = path / f"{path.name}{suffix}"
        if candidate.exists():
            return candidate
    found = sorted(p for p in path.iterdir() if p.suffix in (".mcap", ".db3"))
    return found[0] if found else None


def is_unfinished(path: Path) -> bool:
    """True for a bag folder whose writer never finished (no ``metadata.yaml``)."""
    return path.is_dir() and not (path / "metadata.yaml").exists() and (
        (path / PARTIAL_FILE).exists() or storage_file(path) is not None
    )


def recover_bag(path: str | Path) -> RecoveryResult:
    """Make a bag left by a killed writer readable (see the module doc); a complete bag is left alone."""
    path = Path(path)
    if not path.is_dir():
        raise BagError(f"{path}: not a bag folder")
    if (path / "metadata.yaml").exists():
        return RecoveryResult(path, False, -1, -1, None)
    source = storage_file(path)
    if source is None:
        raise BagError(f"{path}: no .mcap or .db3 file to recover")
    partial: dict[str, Any] = {}
    if (path / PARTIAL_FILE).exists():
        try:
            partial = yaml.safe_load((path / PARTIAL_FILE).read_text(encoding="utf-8")) or {}
        except (OSError, yaml.YAMLError) as error:
            raise BagError(f"{path / PARTIAL_FILE}: unreadable ({error})") from None
    custom = dict(partial.get("custom_data") or {})
    dt_ns = int(partial.get("dt_ns") or round(DEFAULT_DT * 1e9))
    try:
        if source.suffix == ".mcap":
            channels, messages = scan_mcap(source)
            storage = "mcap"
        else:
            channels, messages = scan_sqlite(source)
            storage = "sqlite3"
    except BagError:
        raise
    except Exception as error:  # noqa: BLE001
        raise BagError(f"{source}: cannot recover ({error})") from None
    last_step = max((ts for _, ts, _ in messages), default=-dt_ns) // dt_ns
    custom["ephem.recovered"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    custom["ephem.last_step"] = str(last_step)
    work = path / ".recover"
    shutil.rmtree(work, ignore_errors=True)
    fresh = work / path.name  # same folder name -> same storage file name
    _rewrite(fresh, storage, channels, messages, custom)
    backup = source.with_name(source.name + KILLED_SUFFIX)
    for leftover in (source.with_name(source.name + "-journal"), source.with_name(source.name + "-wal")):
        if leftover.exists():
            leftover.rename(leftover.with_name(leftover.name + KILLED_SUFFIX))
    os.replace(source, backup)
    new_storage = storage_file(fresh)
    assert new_storage is not None
    os.replace(new_storage, path / source.name)
    os.replace(fresh / "metadata.yaml", path / "metadata.yaml")
    shutil.rmtree(work, ignore_errors=True)
    (path / PARTIAL_FILE).unlink(missing_ok=True)
    return RecoveryResult(path, True, len(messages), last_step, backup)


def scan_mcap(path: Path) -> tuple[Channels, Messages]:
    """Every complete channel and message record of a possibly truncated mcap file.

    The ``mcap`` package's :class:`~mcap.stream_reader.StreamReader` reads
    the records in file order (chunks decompressed, their records yielded).
    It never yields a torn record: a record cut by the end of the file ends
    the iteration with :class:`~mcap.exceptions.EndOfFile` (or a
    ``struct.error`` when the cut falls inside a length field) before it is
    yielded, so what was yielded until then is what reached the disk whole.
    """
    from mcap.exceptions import EndOfFile, InvalidMagic, McapError
    from mcap.records import Channel, DataEnd, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, tuple[str, str]] = {}  # id -> (name, definition)
    channels: Channels = {}
    messages: Messages = []
    with path.open("rb") as handle:
        try:
            for record in StreamReader(handle).records:
                if isinstance(record, Schema):
                    schemas[record.id] = (record.name, record.data.decode("utf-8"))
                elif isinstance(record, Channel):
                    name, msgdef = schemas.get(record.schema_id, ("", ""))
                    qos = record.metadata.get("offered_qos_profiles", "")
                    channels[record.id] = (record.topic, name, msgdef, qos)
                elif isinstance(record, Message):
                    messages.append((record.channel_id, record.log_time, bytes(record.data)))
                elif isinstance(record, DataEnd):
                    break  # what follows is the summary: nothing new
        except InvalidMagic:
            raise BagError(f"{path}: not an mcap file (bad magic)") from None
        except (EndOfFile, struct.error):
            pass  # the file ends inside a record: the rest never reached the disk
        except McapError as error:
            raise BagError(f"{path}: cannot recover ({error})") from None
    messages.sort(key=lambda m: m[1])  # stable: keeps the write order within a time stamp
    return channels, messages


def scan_sqlite(path: Path) -> tuple[Channels, Messages]:
    """Every committed topic and message of a ``.db3`` (opening it rolls a hot journal back)."""
    conn = sqlite3.connect(f"file:{path}", uri=True)
    try:
        definitions: dict[str, str] = dict(
            conn.execute("SELECT topic_type, encoded_message_definition FROM message_definitions")
        )
        channels: Channels = {
            tid: (name, msgtype, definitions.get(msgtype, ""), qos)
            for tid, name, msgtype, qos in conn.execute(
                "SELECT id, name, type, offered_qos_profiles FROM topics ORDER BY id"
            )
        }
        messages: Messages = [
            (tid, ts, bytes(data))
            for tid, ts, data in conn.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY id")
        ]
    finally:
        conn.close()
    messages.sort(key=lambda m: m[1])
    return channels, messages


def _rewrite(
    path: Path,
    storage: str,
    channels: Channels,
    messages: Messages,
    custom: Mapping[str, str],
) -> None:
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.metadata import parse_qos
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    path.parent.mkdir(parents=True, exist_ok=True)
    writer = Writer(path, version=9, storage_plugin=storage_plugin(storage))
    for key, value in custom.items():
        writer.set_custom_data(key, str(value))
    store = get_typestore(Stores.EMPTY)
    connections = {}
    with writer:
        for cid, (topic, msgtype, msgdef, qos) in sorted(channels.items()):
            if not msgdef:
                msgdef_text, _ = typestore().generate_msgdef(msgtype, ros_version=2)
                msgdef = msgdef_text
            store.register(get_types_from_msg(msgdef, msgtype))
            try:
                profiles = parse_qos(qos) if qos else []
            except Exception:  # noqa: BLE001  (QoS is informative only)
                profiles = []
            connections[cid] = writer.add_connection(
                topic, msgtype, msgdef=msgdef, rihs01=store.hash_rihs01(msgtype), offered_qos_profiles=profiles
            )
        for cid, timestamp, data in messages:
            if cid in connections:
                writer.write(connections[cid], timestamp, data)
