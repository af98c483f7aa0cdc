"""Message types of ephem bags: the typestore, and dataclass <-> rosbags message conversion.

``ephem_interfaces/msg/*`` are registered from the package's ``.msg`` files
(:func:`msg_dir`), standard types (``rosgraph_msgs/msg/Clock``,
``geometry_msgs/msg/Twist``) come from the ROS 2 Jazzy typestore. Step ``k``
is stamped ``k * dt`` in nanoseconds (:func:`dt_ns_of`), the simulated time of
``/clock``; a ``/clock`` message is written and read as the int step.
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ephem_core.config.world import DT
from ephem_core.errors import BagError
from ephem_core.trial_key import MAC_SIZE
from ephem_core.messages import (
    Command,
    KnowledgeQuery,
    KnowledgeResponse,
    KnowledgeState,
    Observation,
    WorldEvent,
    WorldState,
)

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

__all__ = [
    "CLOCK_TYPE",
    "DATACLASS_TYPES",
    "DEFAULT_DT",
    "INTERFACES",
    "TYPE_DATACLASSES",
    "clock_cdr",
    "dt_ns_of",
    "from_ros",
    "msg_dir",
    "msgtype_of",
    "to_ros",
    "typestore",
]

INTERFACES = "ephem_interfaces"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
DEFAULT_DT = DT  # seconds per step when a bag's metadata gives no world.dt (the model's default)

# dataclass -> ROS type name; the reverse map is used by the reader.
DATACLASS_TYPES: dict[type[DataclassInstance], str] = {
    KnowledgeQuery: f"{INTERFACES}/msg/KnowledgeQuery",
    KnowledgeResponse: f"{INTERFACES}/msg/KnowledgeResponse",
    KnowledgeState: f"{INTERFACES}/msg/KnowledgeState",
    WorldEvent: f"{INTERFACES}/msg/WorldEvent",
    WorldState: f"{INTERFACES}/msg/WorldState",
    Observation: f"{INTERFACES}/msg/Observation",
    Command: f"{INTERFACES}/msg/Command",
}
TYPE_DATACLASSES: dict[str, type[DataclassInstance]] = {name: cls for cls, name in DATACLASS_TYPES.items()}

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
    source = Path(__file__).resolve().parents[3] / INTERFACES / "msg"
    if any(source.glob("*.msg")):
        return source
    raise BagError(
        f"{source}: no .msg files of {INTERFACES} found (neither installed in the ament index nor in the source tree)"
    )


# The wire's authentication code (ephem_core.trial_key): the first field of every ephem message,
# zeros in a bag (a bag recorded before it has no such field and reads the same).
MAC_FIELD = "mac"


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
    from rosbags.interfaces import Nodetype

    _, fields = typestore().fielddefs[msgtype]
    plan: list[tuple[str, str, Any]] = []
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


# A /clock message is 4 bytes of CDR header (little endian) and builtin_interfaces/Time
# (int32 sec, uint32 nanosec). It is the one message of every step, and rosbags' generic
# path (message object, then serialize_cdr) costs about 10 µs for these 12 bytes, a few % of
# a 50-robot step; tests/analysis/test_bag_writer_fast.py checks the bytes against rosbags'.
_CDR_LE = b"\x00\x01\x00\x00"
_TIME = struct.Struct("<iI")


def clock_cdr(step: int, dt_ns: int) -> bytes:
    """The CDR bytes of the ``rosgraph_msgs/msg/Clock`` of ``step``, exactly as rosbags serialises it."""
    sec, nanosec = divmod(int(step) * dt_ns, 1_000_000_000)
    return _CDR_LE + _TIME.pack(sec, nanosec)  # struct.error beyond int32 seconds, as rosbags


def to_ros(message: Any, dt_ns: int) -> tuple[str, Any]:
    """(type name, rosbags message object) for a dataclass message or a clock step."""
    store = typestore()
    msgtype = msgtype_of(message)
    if msgtype == CLOCK_TYPE:
        sec, nanosec = divmod(int(message) * dt_ns, 1_000_000_000)
        time_ = store.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)
        return msgtype, store.types[CLOCK_TYPE](clock=time_)
    values: dict[str, Any] = {}
    try:
        for name, how, dtype in _field_plan(msgtype):
            if name == MAC_FIELD:  # checked by the recorder, never stored: the same bag from both backends
                values[name] = np.zeros(MAC_SIZE, dtype=dtype)
            elif how == "base":
                values[name] = getattr(message, name)
            elif how == "array":
                values[name] = np.asarray(getattr(message, name), dtype=dtype)
            else:  # Command.velocity: the unicycle's linear.x and angular.z
                vector = store.types["geometry_msgs/msg/Vector3"]
                values[name] = store.types["geometry_msgs/msg/Twist"](
                    linear=vector(x=float(message.linear), y=0.0, z=0.0),
                    angular=vector(x=0.0, y=0.0, z=float(message.angular)),
                )
    except AttributeError:
        # A dataclass out of step with its .msg (tests/test_messages.py guards ours).
        raise BagError(f"cannot record a {type(message).__name__} as {msgtype}: it has no field {name!r}") from None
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
        if cls is KnowledgeState and not hasattr(msg, name):
            continue  # a bag recorded before the learning modes' fields: their defaults (0)
        value = getattr(msg, name)
        values[name] = value.tolist() if isinstance(value, np.ndarray) else value
    return cls(**values)


def dt_ns_of(metadata: Mapping[str, Any]) -> int:
    """Nanoseconds per step from a trial spec dict's ``world.dt`` (default :data:`DEFAULT_DT`)."""
    world = metadata.get("world") or {}
    dt = world.get("dt", DEFAULT_DT) if isinstance(world, Mapping) else DEFAULT_DT
    dt_ns = round(float(dt) * 1e9)
    if dt_ns <= 0:
        raise BagError(f"world.dt must be > 0, got {dt!r}")
    return dt_ns
