"""Conversion between the batch dataclasses (``ephem_core.batch``) and their ROS messages.

Arrays go into the messages as ``array.array`` built from the numpy arrays'
bytes: rclpy copies those with one memcpy, where a list or a numpy array
costs a Python-level loop or a type check per element (50 robots: 13 µs to
build the message against 36 µs from lists and 74 µs from numpy arrays).
Received arrays stay ``array.array``; :meth:`ObservationBatch.observations`
reads them with ``tolist()``.
"""

from __future__ import annotations

from array import array
from typing import Any

import numpy as np

from ephem_interfaces import msg as ros

from ephem_core.batch import CommandBatch, ObservationBatch
from ephem_core.trial_key import MAC_END

__all__ = ["observation_batch_to_ros", "observation_batch_from_ros", "command_batch_to_ros",
           "command_batch_from_ros", "step_of_serialised"]

# ObservationBatch and CommandBatch begin ``uint8[16] mac, uint32 step`` (their .msg files): after the
# 4-byte CDR header and the code, the step is the next 4 bytes, already aligned.
STEP_END = MAC_END + 4
CDR_LITTLE_ENDIAN = b"\x00\x01"  # the encapsulation header's kind (ROS 2 on every platform it runs on)


def step_of_serialised(data: bytes) -> int | None:
    """The step of a serialised batch, read from its bytes without deserialising (None if unreadable).

    A host's first look at a batch: a replay of a step it has taken is dropped at
    this cost, before its code is checked (issue 27, item 5).
    """
    if len(data) < STEP_END or data[:2] != CDR_LITTLE_ENDIAN:
        return None
    return int.from_bytes(data[MAC_END:STEP_END], "little")


def _array(code: str, values: Any, dtype: Any) -> array[Any]:
    out = array(code)
    out.frombytes(np.ascontiguousarray(values, dtype=dtype).tobytes())
    return out


def observation_batch_to_ros(b: ObservationBatch) -> ros.ObservationBatch:
    m = ros.ObservationBatch(check_fields=False, step=b.step, knowledge_expected=b.knowledge_expected)
    m.knowledge_sent = _array("I", b.knowledge_sent, np.uint32)
    m.pose = _array("d", b.pose, np.float64)
    m.carrying = _array("i", b.carrying, np.int32)
    m.carrying_colour = _array("B", b.carrying_colour, np.uint8)
    m.target_offsets = _array("I", b.target_offsets, np.uint32)
    m.target_ids = _array("i", b.target_ids, np.int32)
    m.target_colours = _array("B", b.target_colours, np.uint8)
    m.target_xy = _array("d", b.target_xy, np.float64)
    m.robot_offsets = _array("I", b.robot_offsets, np.uint32)
    m.robot_xy = _array("d", b.robot_xy, np.float64)
    return m


def observation_batch_from_ros(m: ros.ObservationBatch) -> ObservationBatch:
    return ObservationBatch(m.step, m.knowledge_expected, m.pose, m.carrying, m.carrying_colour, m.target_offsets,
                            m.target_ids, m.target_colours, m.target_xy, m.robot_offsets, m.robot_xy,
                            m.knowledge_sent)


def command_batch_to_ros(b: CommandBatch) -> ros.CommandBatch:
    m = ros.CommandBatch(check_fields=False, step=b.step, host=b.host)
    m.robots = array("I", b.robots)
    m.linear = array("d", b.linear)
    m.angular = array("d", b.angular)
    m.action = array("B", b.action)
    m.target_id = array("i", b.target_id)
    m.knowledge_sent = array("I", b.knowledge_sent)
    m.states_published = array("I", b.states_published)
    return m


def command_batch_from_ros(m: ros.CommandBatch) -> CommandBatch:
    return CommandBatch(m.step, m.host, m.robots.tolist(), m.linear, m.angular, m.action, m.target_id,
                        m.knowledge_sent, m.states_published)
