"""The bag writer's cheap paths write what its general path writes, byte for byte."""

from __future__ import annotations

import random

import pytest
from analysis_helpers import Capture

from ephem_analysis.bags import BagError, BagWriter
from ephem_analysis.bags.types import CLOCK_TYPE, clock_cdr, to_ros, typestore


def raw_messages(bag):
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        return [(connection.topic, stamp, bytes(data)) for connection, stamp, data in reader.messages()]


@pytest.mark.parametrize("dt_ns", [100_000_000, 50_000_000, 1_000_000_000, 7])
def test_clock_bytes_are_rosbags_own(dt_ns):
    store = typestore()
    rng = random.Random(dt_ns)
    steps = [*range(200), *(rng.randrange(2**31 * 1_000_000_000 // dt_ns) for _ in range(500))]
    for step in steps:
        msgtype, message = to_ros(step, dt_ns)
        assert msgtype == CLOCK_TYPE
        assert clock_cdr(step, dt_ns) == bytes(store.serialize_cdr(message, msgtype)), step


def test_a_clock_beyond_int32_seconds_is_a_bag_error(tmp_path):
    with BagWriter(tmp_path / "bag", {"world": {"dt": 1.0}}) as writer, \
            pytest.raises(BagError, match=rf"{tmp_path / 'bag'}: cannot serialise {CLOCK_TYPE} on /clock"):
        writer.write("/clock", 2**31, 2**31)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_write_step_writes_what_write_writes(tmp_path, demo_spec, storage):
    """A demo trial handed over step by step (the engine) and message by message: the same bag content."""
    from ephem_bringup.engine import run_trial

    capture = Capture()
    with BagWriter(tmp_path / "by_step", demo_spec.to_dict(), storage=storage, flush_every_steps=50) as writer:
        run_trial(demo_spec, sinks=[capture, writer])
    with BagWriter(tmp_path / "by_message", demo_spec.to_dict(), storage=storage, flush_every_steps=50) as writer:
        for topic, step, message in capture.messages:
            writer.write(topic, step, message)
    by_step, by_message = raw_messages(tmp_path / "by_step"), raw_messages(tmp_path / "by_message")
    assert len(by_step) == len(capture.messages) > demo_spec.iterations
    assert by_step == by_message
