"""Write a trial as a rosbag2 bag (``rosbags``, format version 9) and recover killed bags.

:class:`BagWriter` is the one writer of ephem bags: the ``inproc`` engine
uses it as a trial sink (``run_trial(spec, sinks=[writer])``) and the ROS
``record`` node uses it for what it receives, so both backends leave the same
bag. A bag is a folder::

    T1K_trial00/
      metadata.yaml          rosbag2 metadata, version 9, written at close
      T1K_trial00.mcap       (or .db3 with storage="sqlite3")
      ephem_partial.yaml     only while the bag is open (see "Killed writers")

Content
-------
* Message types: ``ephem_interfaces/msg/*`` registered from the package's
  ``.msg`` files (:func:`msg_dir`), standard types (``rosgraph_msgs/msg/Clock``,
  ``geometry_msgs/msg/Twist``) from the ROS 2 Jazzy typestore. Each
  connection stores the full definition, so a reader needs no ``.msg`` files.
* Timestamps: step ``k`` is stamped ``k * dt`` in nanoseconds (``dt`` from the
  metadata's ``world.dt``, default 0.01 s), the simulated time of ``/clock``.
* ``custom_data`` (strings only, rosbag2 v9): ``ephem.spec`` (the trial spec
  dict as JSON: config, condition, trial, seed, iterations, kinds, ...),
  ``ephem.condition``, ``ephem.trial``, ``ephem.seed``, ``ephem.version``
  (software version), ``ephem.format`` (this layout's version), and at close
  ``ephem.last_step`` and ``ephem.closed``.

Flushing
--------
rosbags keeps data in memory until close: the mcap writer holds the current
chunk (up to 1 MiB) in a buffer, the sqlite3 writer keeps one open
transaction. :meth:`BagWriter.flush` closes the mcap chunk and flushes the
file, or commits the sqlite3 transaction; the writer calls it automatically
before the first message of every step that is a multiple of
``flush_every_steps`` (and every ``flush_every_seconds`` if given). So a
killed writer loses at most the steps since the last flush.

Killed writers (measured, rosbags 0.11.9)
-----------------------------------------
A SIGKILLed (or crashed, or out-of-disk) writer never writes
``metadata.yaml``, and the storage file lacks its end:

* mcap: the file ends after the last flushed chunk (or inside a chunk that
  was half written): no summary, no footer. rosbags refuses it ("File end
  magic is invalid"), and without ``metadata.yaml`` no rosbag2 reader opens
  the folder at all.
* sqlite3: every committed transaction is in the ``.db3``; the uncommitted
  one is in a hot rollback journal (``.db3-journal``), which rosbags'
  reader, opening the file ``immutable``, would not roll back.

:func:`recover_bag` (CLI: ``analyze --recover BAG``) makes such a bag
readable: it scans the storage file for every complete record (mcap) or
opens it with sqlite so that the journal is rolled back (sqlite3), rewrites
the messages into a fresh, finalised storage file with the original
connections and the ``custom_data`` saved in ``ephem_partial.yaml`` at open,
plus ``ephem.recovered``; the original file is kept as ``<file>.killed``.
The result holds every message up to the last flush (and, for mcap, any
later chunk that reached the disk whole).
"""

from __future__ import annotations

import errno
import functools
import json
import os
import shutil
import signal
import sqlite3
import struct
import sys
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ephem_core.errors import EphemError
from ephem_core.messages import (
    Command,
    KnowledgeQuery,
    KnowledgeResponse,
    KnowledgeState,
    Observation,
    WorldEvent,
    WorldState,
)

INTERFACES = "ephem_interfaces"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
FORMAT_VERSION = "1"
PARTIAL_FILE = "ephem_partial.yaml"
KILLED_SUFFIX = ".killed"
DEFAULT_DT = 0.01

# dataclass -> ROS type name; the reverse map is used by the reader.
DATACLASS_TYPES: dict[type, str] = {
    KnowledgeQuery: f"{INTERFACES}/msg/KnowledgeQuery",
    KnowledgeResponse: f"{INTERFACES}/msg/KnowledgeResponse",
    KnowledgeState: f"{INTERFACES}/msg/KnowledgeState",
    WorldEvent: f"{INTERFACES}/msg/WorldEvent",
    WorldState: f"{INTERFACES}/msg/WorldState",
    Observation: f"{INTERFACES}/msg/Observation",
    Command: f"{INTERFACES}/msg/Command",
}
TYPE_DATACLASSES: dict[str, type] = {name: cls for cls, name in DATACLASS_TYPES.items()}

_DTYPES = {
    "float64": np.float64,
    "float32": np.float32,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "bool": np.bool_,
    "byte": np.uint8,
    "char": np.uint8,
}


class BagError(EphemError):
    """A bag cannot be written, read or recovered; the message starts with the bag's path."""


# ---------------------------------------------------------------------------
# message definitions and conversion


def msg_dir() -> Path:
    """The folder of ephem_interfaces' ``.msg`` files.

    The installed package's ``share/ephem_interfaces/msg`` (ament index) when
    ``ament_index_python`` finds it, else the source tree's
    ``src/ephem_interfaces/msg`` next to this package.
    """
    try:
        from ament_index_python.packages import get_package_share_directory

        share = Path(get_package_share_directory(INTERFACES)) / "msg"
        if any(share.glob("*.msg")):
            return share
    except Exception:  # not importable, or the package is not installed  # noqa: BLE001
        pass
    source = Path(__file__).resolve().parents[2] / INTERFACES / "msg"
    if any(source.glob("*.msg")):
        return source
    raise BagError(
        f"{source}: no .msg files of {INTERFACES} found (neither installed in the ament index nor in the source tree)"
    )


@functools.lru_cache(maxsize=1)
def typestore() -> Any:
    """The Jazzy typestore plus every ephem_interfaces message (cached per process)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    for path in sorted(msg_dir().glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(encoding="utf-8"), f"{INTERFACES}/msg/{path.stem}"))
    store.register(types)
    return store


def msgtype_of(message: Any) -> str:
    """The ROS type name of a dataclass message (an ``int`` is a ``/clock`` step)."""
    if isinstance(message, int):
        return CLOCK_TYPE
    try:
        return DATACLASS_TYPES[type(message)]
    except KeyError:
        raise BagError(f"cannot record a {type(message).__name__}: not an ephem message") from None


@functools.cache
def _field_plan(msgtype: str) -> list[tuple[str, str, Any]]:
    """(field, how, dtype) per field of an ephem message: 'base', 'array' or 'twist'."""
    from rosbags.typesys.base import Nodetype

    _, fields = typestore().fielddefs[msgtype]
    plan = []
    for name, (node, detail) in fields:
        if node == Nodetype.BASE:
            plan.append((name, "base", None))
        elif node in (Nodetype.ARRAY, Nodetype.SEQUENCE) and detail[0][0] == Nodetype.BASE:
            plan.append((name, "array", _DTYPES[detail[0][1][0]]))
        elif node == Nodetype.NAME and detail == "geometry_msgs/msg/Twist":
            plan.append((name, "twist", None))
        else:
            raise BagError(f"{msgtype}.{name}: field type not supported by the bag writer")
    return plan


def to_ros(message: Any, dt_ns: int) -> tuple[str, Any]:
    """(type name, rosbags message object) for a dataclass message or a clock step."""
    store = typestore()
    msgtype = msgtype_of(message)
    if msgtype == CLOCK_TYPE:
        sec, nanosec = divmod(int(message) * dt_ns, 1_000_000_000)
        time_ = store.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)
        return msgtype, store.types[CLOCK_TYPE](clock=time_)
    values: dict[str, Any] = {}
    for name, how, dtype in _field_plan(msgtype):
        if how == "base":
            values[name] = getattr(message, name)
        elif how == "array":
            values[name] = np.asarray(getattr(message, name), dtype=dtype)
        else:  # Command.velocity: the unicycle's linear.x and angular.z
            vector = store.types["geometry_msgs/msg/Vector3"]
            values[name] = store.types["geometry_msgs/msg/Twist"](
                linear=vector(x=float(message.linear), y=0.0, z=0.0),
                angular=vector(x=0.0, y=0.0, z=float(message.angular)),
            )
    return msgtype, store.types[msgtype](**values)


def from_ros(msgtype: str, msg: Any, dt_ns: int = round(DEFAULT_DT * 1e9)) -> Any:
    """The dataclass (or, for ``/clock``, the int step) of a deserialised message."""
    if msgtype == CLOCK_TYPE:
        return round((msg.clock.sec * 1_000_000_000 + msg.clock.nanosec) / dt_ns)
    cls = TYPE_DATACLASSES.get(msgtype)
    if cls is None:
        raise BagError(f"{msgtype}: not an ephem message type")
    values: dict[str, Any] = {}
    for name in cls.__dataclass_fields__:
        if cls is Command and name in ("linear", "angular"):
            values[name] = float(msg.velocity.linear.x if name == "linear" else msg.velocity.angular.z)
            continue
        value = getattr(msg, name)
        values[name] = value.tolist() if isinstance(value, np.ndarray) else value
    return cls(**values)


# ---------------------------------------------------------------------------
# metadata


@functools.lru_cache(maxsize=1)
def software_version() -> str:
    """``ephem <package version> (git <commit>[-dirty]); rosbags <version>``, best effort."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        ours = version("ephem_analysis")
    except PackageNotFoundError:
        ours = _setup_version() or "unknown"
    parts = [f"ephem {ours}"]
    commit = _git_commit()
    if commit:
        parts[0] += f" (git {commit})"
    try:
        parts.append(f"rosbags {version('rosbags')}")
    except PackageNotFoundError:
        pass
    parts.append(f"python {sys.version.split()[0]}")
    return "; ".join(parts)


def _setup_version() -> str | None:
    setup = Path(__file__).resolve().parents[1] / "setup.py"
    try:
        for line in setup.read_text(encoding="utf-8").splitlines():
            line = line.strip()
            if line.startswith("version="):
                return line.split("=", 1)[1].strip(" ,\"'")
    except OSError:
        pass
    return None


def _git_commit() -> str | None:
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(here), "describe", "--always", "--dirty", "--abbrev=12"],
            capture_output=True, text=True, timeout=5, check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def custom_data_for(metadata: Mapping[str, Any]) -> dict[str, str]:
    """The bag's ``custom_data`` (all strings) for a trial spec dict."""
    data = {
        "ephem.format": FORMAT_VERSION,
        "ephem.spec": json.dumps(metadata, sort_keys=True, default=_json_default),
        "ephem.version": software_version(),
    }
    for key in ("experiment", "condition", "trial", "seed", "iterations"):
        if key in metadata:
            data[f"ephem.{key}"] = str(metadata[key])
    return data


def _json_default(value: Any) -> Any:
    if isinstance(value, (tuple, set)):
        return list(value)
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def decode_custom_data(custom: Mapping[str, str] | None) -> dict[str, Any]:
    """``{"spec": {...}, "version": ..., ...}`` from a bag's ``custom_data``."""
    custom = dict(custom or {})
    out: dict[str, Any] = {key.removeprefix("ephem."): value for key, value in custom.items()}
    if "ephem.spec" in custom:
        out["spec"] = json.loads(custom["ephem.spec"])
    return out


def dt_ns_of(metadata: Mapping[str, Any]) -> int:
    world = metadata.get("world") or {}
    dt = world.get("dt", DEFAULT_DT) if isinstance(world, Mapping) else DEFAULT_DT
    dt_ns = round(float(dt) * 1e9)
    if dt_ns <= 0:
        raise BagError(f"world.dt must be > 0, got {dt!r}")
    return dt_ns


# ---------------------------------------------------------------------------
# the writer


def _storage_plugin(storage: str) -> Any:
    from rosbags.rosbag2 import StoragePlugin

    try:
        return {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage]
    except KeyError:
        raise BagError(f"unknown storage {storage!r} (known: mcap, sqlite3)") from None


class BagWriter:
    """A rosbag2 bag of one trial; a trial sink (``write(topic, step, message)``).

    Args:
        path: the bag folder to create (must not exist; its parent is created).
        metadata: the trial spec dict (``TrialSpec.to_dict()``), stored in
            ``custom_data``; ``world.dt`` sets the time stamps.
        storage: ``"mcap"`` (the Jazzy default) or ``"sqlite3"``.
        flush_every_steps: flush before the first message of every step that
            is a multiple of this (0 disables).
        flush_every_seconds: also flush when this much wall time has passed
            since the last flush (None disables); for live recording.

    ``close()`` finalises the bag (index, ``metadata.yaml``). It is
    idempotent and safe to call from a SIGINT/SIGTERM handler, and a
    KeyboardInterrupt never tears a record: SIGINT, SIGTERM and SIGHUP are
    held back (``pthread_sigmask``) while a message, a flush or the close is
    being written, so their Python handlers run between writes. Should a
    handler still run inside a ``write()`` of its own thread, ``close()``
    only marks the bag and the write closes it when done; from another
    thread ``close()`` waits for the write in progress.
    Writing after close raises :class:`BagError`. Every failure raises
    :class:`BagError` naming the bag; after a failed write the bag is left
    as a killed writer would leave it (recover with :func:`recover_bag`).
    """

    def __init__(
        self,
        path: str | Path,
        metadata: Mapping[str, Any],
        storage: str = "mcap",
        flush_every_steps: int = 1000,
        flush_every_seconds: float | None = None,
    ):
        from rosbags.rosbag2 import Writer, WriterError

        self.path = Path(path)
        self.storage = storage
        self.metadata = dict(metadata)
        self.dt_ns = dt_ns_of(self.metadata)
        self.flush_every_steps = int(flush_every_steps)
        self.flush_every_seconds = flush_every_seconds
        self.custom_data = custom_data_for(self.metadata)
        self.last_step = -1
        self.message_count = 0
        self._connections: dict[str, tuple[str, Any]] = {}
        self._next_flush = self.flush_every_steps if self.flush_every_steps > 0 else None
        self._last_flush_time = time.monotonic()
        self._lock = threading.Lock()
        self._local = threading.local()  # .depth > 0 while this thread is inside write()
        self._close_requested = False
        self._closing_data: dict[str, str] = {}  # custom_data written when the bag is finalised
        self._closed = False
        self._failed = False
        plugin = _storage_plugin(storage)
        if self.path.exists():
            raise BagError(f"{self.path}: exists already; a bag is never overwritten")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = Writer(self.path, version=9, storage_plugin=plugin)
            for key, value in self.custom_data.items():
                self._writer.set_custom_data(key, value)
            self._writer.open()
        except WriterError as error:
            raise BagError(f"{self.path}: cannot create bag ({error})") from None
        except OSError as error:
            raise BagError(f"{self.path}: cannot create bag ({error.strerror or error})") from None
        try:
            partial = {
                "storage": storage,
                "dt_ns": self.dt_ns,
                "custom_data": self.custom_data,
                "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "pid": os.getpid(),
            }
            (self.path / PARTIAL_FILE).write_text(yaml.safe_dump(partial, sort_keys=True), encoding="utf-8")
        except OSError as error:
            self._abort()
            raise BagError(f"{self.path}: cannot write {PARTIAL_FILE} ({error.strerror or error})") from None

    # -- context manager -------------------------------------------------
    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: Any) -> None:
        # Finalise even when the trial failed: what was recorded stays readable.
        self.close()

    @property
    def closed(self) -> bool:
        return self._closed

    # -- writing -----------------------------------------------------------
    def write(self, topic: str, step: int, message: Any) -> None:
        """Record ``message`` (an ephem dataclass, or the int step on ``/clock``) of step ``step``."""
        msgtype, ros = to_ros(message, self.dt_ns)
        try:
            data = typestore().serialize_cdr(ros, msgtype)
        except Exception as error:  # noqa: BLE001  (rosbags raises several types)
            raise BagError(f"{self.path}: cannot serialise {msgtype} on {topic}: {error}") from None
        self.write_serialized(topic, msgtype, step, data)

    def write_serialized(self, topic: str, msgtype: str, step: int, data: bytes | memoryview) -> None:
        """Record an already CDR-serialised message (e.g. from an rclpy ``raw=True`` subscription)."""
        blocked = _block_signals()
        self._local.depth = getattr(self._local, "depth", 0) + 1
        try:
            with self._lock:
                self._write_locked(topic, msgtype, int(step), data)
        finally:
            self._local.depth -= 1
            _restore_signals(blocked)
        if self._close_requested:
            self.close()

    def _inside_write(self) -> bool:
        return getattr(self._local, "depth", 0) > 0

    def _write_locked(self, topic: str, msgtype: str, step: int, data: bytes | memoryview) -> None:
        if self._closed or self._failed:
            raise BagError(f"{self.path}: bag is {'closed' if self._closed else 'broken by an earlier error'}")
        if step < 0:
            raise BagError(f"{self.path}: negative step {step} on {topic}")
        if self._next_flush is not None and step >= self._next_flush:
            self._flush_locked()
            # Never further than one interval ahead of the last one: a message
            # stamped far in the future must not turn flushing off.
            self._next_flush = min((step // self.flush_every_steps + 1) * self.flush_every_steps,
                                   self._next_flush + self.flush_every_steps)
        elif (self.flush_every_seconds is not None
              and time.monotonic() - self._last_flush_time >= self.flush_every_seconds):
            self._flush_locked()
        try:
            connection = self._connection(topic, msgtype)
            self._writer.write(connection, step * self.dt_ns, data)
        except BagError:
            raise
        except (OSError, sqlite3.Error) as error:
            self._fail()
            raise BagError(
                f"{self.path}: write failed ({_describe(error)}); the bag holds what was flushed "
                f"before step {step}, recover it with `analyze --recover {self.path}`"
            ) from None
        self.message_count += 1
        self.last_step = max(self.last_step, step)

    def _connection(self, topic: str, msgtype: str) -> Any:
        known = self._connections.get(topic)
        if known is not None:
            if known[0] != msgtype:
                raise BagError(f"{self.path}: topic {topic} has type {known[0]}, got a {msgtype}")
            return known[1]
        from rosbags.rosbag2 import WriterError

        try:
            connection = self._writer.add_connection(topic, msgtype, typestore=typestore())
        except WriterError as error:
            raise BagError(f"{self.path}: cannot add topic {topic} ({error})") from None
        except KeyError:
            raise BagError(f"{self.path}: unknown message type {msgtype} for {topic}") from None
        self._connections[topic] = (msgtype, connection)
        return connection

    # -- flushing ------------------------------------------------------------
    def flush(self) -> None:
        """Make everything written so far survive a SIGKILL of this process."""
        if self._inside_write():
            return  # called from a signal handler during our own write: the lock is ours
        blocked = _block_signals()
        try:
            with self._lock:
                if not (self._closed or self._failed):
                    self._flush_locked()
        finally:
            _restore_signals(blocked)

    def _flush_locked(self) -> None:
        storage = self._writer.storage
        try:
            if hasattr(storage, "close_chunk"):  # mcap: end the chunk in memory, hand it to the OS
                if storage.chunk.bio.tell():
                    storage.close_chunk()
                storage.bio.flush()
            elif hasattr(storage, "conn"):  # sqlite3: commit the open transaction
                storage.conn.commit()
        except (OSError, sqlite3.Error) as error:
            self._fail()
            raise BagError(
                f"{self.path}: flush failed ({_describe(error)}); recover with `analyze --recover {self.path}`"
            ) from None
        self._last_flush_time = time.monotonic()

    # -- closing ---------------------------------------------------------------
    def set_closing_data(self, key: str, value: str) -> None:
        """A ``custom_data`` entry written when the bag is finalised (e.g. the recorder's audit)."""
        self._closing_data[key] = value

    def close(self) -> None:
        """Finalise the bag; idempotent, signal-handler safe (see the class doc)."""
        if self._closed or self._failed:
            return
        if self._inside_write():
            # Called from a signal handler that interrupted our own write():
            # finish that write first, write_serialized() closes right after.
            self._close_requested = True
            return
        blocked = _block_signals()
        try:
            self._close_locked()
        finally:
            _restore_signals(blocked)

    def _close_locked(self) -> None:
        with self._lock:
            if self._closed or self._failed:
                return
            self._closed = True  # a second signal during close returns at once
            self._writer.set_custom_data("ephem.last_step", str(self.last_step))
            self._writer.set_custom_data("ephem.closed", time.strftime("%Y-%m-%dT%H:%M:%S%z"))
            for key, value in self._closing_data.items():
                self._writer.set_custom_data(key, value)
            try:
                self._writer.close()
            except (OSError, sqlite3.Error) as error:
                self._failed = True
                self._abort()
                raise BagError(
                    f"{self.path}: cannot finalise bag ({_describe(error)}); "
                    f"recover with `analyze --recover {self.path}`"
                ) from None
            try:
                (self.path / PARTIAL_FILE).unlink(missing_ok=True)
            except OSError:
                pass  # harmless: metadata.yaml exists, readers ignore the file

    def _fail(self) -> None:
        self._failed = True
        self._abort()

    def _abort(self) -> None:
        try:
            self._writer.abort()
        except Exception:  # noqa: BLE001
            pass


# SIGINT/SIGTERM/SIGHUP are held back while a message or the index is being
# written: Python runs signal handlers between bytecodes, and a handler that
# raises (KeyboardInterrupt) in the middle of rosbags' record writing would
# leave a torn record in the chunk that close() then finalises. Held back,
# the handler runs right after the write, when the bag is consistent.
_HELD_SIGNALS = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}


def _block_signals() -> Any:
    try:
        return signal.pthread_sigmask(signal.SIG_BLOCK, _HELD_SIGNALS)
    except (AttributeError, OSError, ValueError):  # no pthread_sigmask on this platform
        return None


def _restore_signals(previous: Any) -> None:
    if previous is not None:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _describe(error: BaseException) -> str:
    if isinstance(error, OSError):
        if error.errno == errno.ENOSPC:
            return "disk full"
        return error.strerror or str(error)
    return str(error)


# ---------------------------------------------------------------------------
# recovery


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
            schemas, channels, messages = _scan_mcap(source)
            storage = "mcap"
        else:
            schemas, channels, messages = _scan_sqlite(source)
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
    _rewrite(fresh, storage, schemas, channels, messages, custom)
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


# (topic, msgtype, msgdef text, qos text) per channel id; messages (channel id, timestamp, data)
Channels = dict[int, tuple[str, str, str, str]]
Messages = list[tuple[int, int, bytes]]

_MCAP_MAGIC = b"\x89MCAP0\r\n"


def _scan_mcap(path: Path) -> tuple[dict[int, tuple[str, str, str]], Channels, Messages]:
    """Every complete schema, channel and message record of a possibly truncated mcap file."""
    data = path.read_bytes()
    if not data.startswith(_MCAP_MAGIC):
        raise BagError(f"{path}: not an mcap file (bad magic)")
    schemas: dict[int, tuple[str, str, str]] = {}
    channels: Channels = {}
    messages: Messages = []

    def string(buf: bytes, pos: int) -> tuple[str, int]:
        (size,) = struct.unpack_from("<I", buf, pos)
        end = pos + 4 + size
        if end > len(buf):
            raise struct.error("string past record end")
        return buf[pos + 4:end].decode("utf-8"), end

    def records(buf: bytes, pos: int, end: int):
        while pos + 9 <= end:
            op = buf[pos]
            (size,) = struct.unpack_from("<Q", buf, pos + 1)
            body_end = pos + 9 + size
            if body_end > end:
                return  # truncated record: the rest never reached the disk
            yield op, buf[pos + 9:body_end]
            pos = body_end

    def take(op: int, body: bytes) -> None:
        if op == 0x03:  # schema
            (sid,) = struct.unpack_from("<H", body, 0)
            name, pos = string(body, 2)
            encoding, pos = string(body, pos)
            (size,) = struct.unpack_from("<I", body, pos)
            schemas[sid] = (name, encoding, body[pos + 4:pos + 4 + size].decode("utf-8"))
        elif op == 0x04:  # channel
            cid, sid = struct.unpack_from("<HH", body, 0)
            topic, pos = string(body, 4)
            _encoding, pos = string(body, pos)
            (size,) = struct.unpack_from("<I", body, pos)
            meta = body[pos + 4:pos + 4 + size]
            qos = ""
            mpos = 0
            while mpos < len(meta):
                key, mpos = string(meta, mpos)
                value, mpos = string(meta, mpos)
                if key == "offered_qos_profiles":
                    qos = value
            name, _, msgdef = schemas.get(sid, ("", "", ""))
            channels[cid] = (topic, name, msgdef, qos)
        elif op == 0x05:  # message
            cid, _seq, log_time, _publish = struct.unpack_from("<HIQQ", body, 0)
            messages.append((cid, log_time, bytes(body[22:])))

    # header record (op 0x01) follows the magic
    for op, body in records(data, len(_MCAP_MAGIC), len(data)):
        if op == 0x06:  # chunk: start, end, uncompressed size, crc, compression, records
            pos = 8 + 8 + 8 + 4
            compression, pos = string(body, pos)
            (size,) = struct.unpack_from("<Q", body, pos)
            inner = body[pos + 8:pos + 8 + size]
            if compression == "zstd":
                if sys.version_info >= (3, 14):
                    from compression import zstd
                else:
                    from backports import zstd
                inner = zstd.decompress(inner)
            elif compression:
                raise BagError(f"{path}: chunk compression {compression!r} not supported by recovery")
            for inner_op, inner_body in records(inner, 0, len(inner)):
                take(inner_op, inner_body)
        elif op in (0x03, 0x04, 0x05):
            take(op, body)
        elif op == 0x0F:  # data end: what follows is the summary
            break
    messages.sort(key=lambda m: m[1])  # stable: keeps the write order within a time stamp
    return schemas, channels, messages


def _scan_sqlite(path: Path) -> tuple[dict[int, tuple[str, str, str]], Channels, Messages]:
    """Every committed topic and message of a ``.db3`` (opening it rolls a hot journal back)."""
    conn = sqlite3.connect(f"file:{path}", uri=True)
    try:
        definitions = {
            name: text
            for name, text in conn.execute(
                "SELECT topic_type, encoded_message_definition FROM message_definitions"
            )
        }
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
    return {}, channels, messages


def _rewrite(
    path: Path,
    storage: str,
    _schemas: dict[int, tuple[str, str, str]],
    channels: Channels,
    messages: Messages,
    custom: Mapping[str, str],
) -> None:
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.metadata import parse_qos
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    path.parent.mkdir(parents=True, exist_ok=True)
    writer = Writer(path, version=9, storage_plugin=_storage_plugin(storage))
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
