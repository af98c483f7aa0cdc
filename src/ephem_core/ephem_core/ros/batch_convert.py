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


# Each array field of the batch messages and its array.array typecode (a C type, as numpy's dtype of the same letter).
OBSERVATION_ARRAYS = {"knowledge_sent": "I", "pose": "d", "carrying": "i", "carrying_colour": "B", "target_offsets": "I",
                      "target_ids": "i", "target_colours": "B", "target_xy": "d", "robot_offsets": "I", "robot_xy": "d"}
COMMAND_ARRAYS = {"robots": "I", "linear": "d", "angular": "d", "action": "B", "target_id": "i", "knowledge_sent": "I",
                  "states_published": "I"}


def observation_batch_to_ros(b: ObservationBatch) -> ros.ObservationBatch:
    m = ros.ObservationBatch(check_fields=False, step=b.step, knowledge_expected=b.knowledge_expected)
    for name, code in OBSERVATION_ARRAYS.items():
        values = array(code)
        values.frombytes(np.ascontiguousarray(getattr(b, name), dtype=code).tobytes())
        setattr(m, name, values)
    return m


def observation_batch_from_ros(m: ros.ObservationBatch) -> ObservationBatch:
    return ObservationBatch(m.step, m.knowledge_expected, m.pose, m.carrying, m.carrying_colour, m.target_offsets,
                            m.target_ids, m.target_colours, m.target_xy, m.robot_offsets, m.robot_xy,
                            m.knowledge_sent)


def command_batch_to_ros(b: CommandBatch) -> ros.CommandBatch:
    m = ros.CommandBatch(check_fields=False, step=b.step, host=b.host)
    for name, code in COMMAND_ARRAYS.items():
        setattr(m, name, array(code, getattr(b, name)))
    return m


def command_batch_from_ros(m: ros.CommandBatch) -> CommandBatch:
    return CommandBatch(m.step, m.host, m.robots.tolist(), m.linear, m.angular, m.action, m.target_id,
                        m.knowledge_sent, m.states_published)
