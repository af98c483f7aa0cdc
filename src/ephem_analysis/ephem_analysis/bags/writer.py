"""Write a trial as a rosbag2 bag (``rosbags``, format version 9): :class:`BagWriter`.

:class:`BagWriter` is the one writer of ephem bags: the ``inproc`` engine
uses it as a trial sink (``run_trial(spec, sinks=[writer])``) and the ROS
``record`` node uses it for what it receives, so both backends leave the same
bag. A bag is a folder::

    T1K_trial00/
      metadata.yaml          rosbag2 metadata, version 9, written at close
      T1K_trial00.mcap       (or .db3 with storage="sqlite3")
      ephem_partial.yaml     only while the bag is open (see "Killed writers")

Each connection stores the full message definition (:mod:`.types`), so a
reader needs no ``.msg`` files; ``custom_data`` holds the trial's spec and
provenance (:mod:`.provenance`).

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

:func:`~ephem_analysis.bags.recovery.recover_bag` (CLI: ``analyze --recover
BAG``) makes such a bag readable from what the writer saved at open in
``ephem_partial.yaml``.
"""

from __future__ import annotations

import contextlib
import errno
import os
import signal
import sqlite3
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from ephem_core.errors import BagError

from ephem_analysis.bags.digest import TopicDigests, with_chunk_crcs
from ephem_analysis.bags.provenance import custom_data_for
from ephem_analysis.bags.types import CLOCK_TYPE, clock_cdr, dt_ns_of, to_ros, typestore

__all__ = ["PARTIAL_FILE", "BagWriter", "storage_plugin"]

PARTIAL_FILE = "ephem_partial.yaml"
ROS_DISTRO = "jazzy"  # the distro ephem's bags are for (metadata.yaml's ros_distro)

def storage_plugin(storage: str) -> Any:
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
        self._digests = TopicDigests()  # what each topic's bytes are: ephem.digests, checked by the reader
        self._closed = False
        self._failed = False
        plugin = storage_plugin(storage)
        if self.path.exists():
            raise BagError(f"{self.path}: exists already; a bag is never overwritten")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = Writer(self.path, version=9, storage_plugin=plugin)
            for key, value in self.custom_data.items():
                self._writer.set_custom_data(key, value)
            self._writer.open()
            if hasattr(self._writer.storage, "close_chunk"):  # mcap: every chunk with its CRC
                with_chunk_crcs(self._writer.storage)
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
        msgtype, data = self._serialise(topic, message)
        self.write_serialized(topic, msgtype, step, data)

    def write_step(self, step: int, records: Sequence[tuple[str, Any]]) -> None:
        """Record a step's ``(topic, message)`` pairs, in order: ``write`` for each, in one go.

        The engine hands over each step this way: the signals are held back
        and the lock taken once per step instead of once per message (two
        ``pthread_sigmask`` system calls each), which is most of what a
        message cost the writer beyond rosbags' own work.
        """
        serialised = [(topic, *self._serialise(topic, message)) for topic, message in records]
        self._write_guarded(int(step), serialised)

    def _serialise(self, topic: str, message: Any) -> tuple[str, bytes | memoryview]:
        if type(message) is int:  # the /clock step: its 12 bytes directly (types.clock_cdr says why)
            msgtype, ros = CLOCK_TYPE, None
        else:
            msgtype, ros = to_ros(message, self.dt_ns)
        try:
            if ros is None:
                return msgtype, clock_cdr(message, self.dt_ns)
            return msgtype, typestore().serialize_cdr(ros, msgtype)
        except Exception as error:  # noqa: BLE001  (rosbags raises several types)
            raise BagError(f"{self.path}: cannot serialise {msgtype} on {topic}: {error}") from None

    def write_serialized(self, topic: str, msgtype: str, step: int, data: bytes | memoryview) -> None:
        """Record an already CDR-serialised message (e.g. from an rclpy ``raw=True`` subscription)."""
        self._write_guarded(int(step), [(topic, msgtype, data)])

    def _write_guarded(self, step: int, serialised: Sequence[tuple[str, str, bytes | memoryview]]) -> None:
        """Write messages of one step with signals held and the lock taken once; a close asked
        for meanwhile (by a signal) happens after."""
        blocked = _block_signals()
        self._local.depth = getattr(self._local, "depth", 0) + 1
        try:
            with self._lock:
                for topic, msgtype, data in serialised:
                    self._write_locked(topic, msgtype, step, data)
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
        self._digests.add(topic, data)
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
        from rosbags.rosbag2.storage_mcap import McapWriter
        from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer

        storage = self._writer.storage
        try:
            if isinstance(storage, McapWriter):  # mcap: end the chunk in memory, hand it to the OS
                if storage.chunk.bio.tell():
                    storage.close_chunk()
                storage.bio.flush()
            elif isinstance(storage, Sqlite3Writer):  # sqlite3: commit the open transaction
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
            self._writer.set_custom_data("ephem.digests", self._digests.to_json())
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
            self._name_the_distro()
            with contextlib.suppress(OSError):  # harmless: metadata.yaml exists, readers ignore the file
                (self.path / PARTIAL_FILE).unlink(missing_ok=True)

    def _name_the_distro(self) -> None:
        """``ros_distro: jazzy`` in metadata.yaml, as rosbag2 on Jazzy writes it (rosbags writes its own
        name there, and has no option for it); the copy inside the storage file keeps rosbags'."""
        meta = self.path / "metadata.yaml"
        try:
            text = meta.read_text(encoding="utf-8")
            tmp = meta.with_suffix(".yaml.tmp")  # replaced in one step, as rosbags writes it
            tmp.write_text(text.replace("\n  ros_distro: rosbags\n", f"\n  ros_distro: {ROS_DISTRO}\n"),
                           encoding="utf-8")
            tmp.replace(meta)
        except OSError:
            pass  # harmless: the bag is whole, its metadata names rosbags as the distro

    def _fail(self) -> None:
        self._failed = True
        self._abort()

    def _abort(self) -> None:
        with contextlib.suppress(Exception):  # the bag is failed already: aborting is best effort
            self._writer.abort()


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
