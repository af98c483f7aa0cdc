"""The batch transport's messages: what the world senses reaches the brains bit for bit."""

from __future__ import annotations

import math

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message

from ephem_core.batch import CommandBatch
from ephem_core.config import load_experiment
from ephem_core.messages import Command
from ephem_core.ros import batch_convert
from ephem_interfaces import msg as ros
from ephem_world.lockstep import WorldRunner

from .swarm_helpers import DEMO


def walked_world(steps: int = 300) -> WorldRunner:
    spec = load_experiment(DEMO).spec("demo", 0)
    runner = WorldRunner(spec.world, spec.seed)
    rng = np.random.default_rng(1)
    for step in range(steps):
        runner.end(step, [Command(step, 0.5, float(rng.uniform(-1, 1))) for _ in spec.kinds])
    return runner


def test_observation_batch_crosses_dds_bit_for_bit():
    runner = walked_world()
    batch = runner.sense(300, 7)
    batch.knowledge_sent = [i % 3 for i in range(batch.n_robots)]
    expected = runner.begin(300, 7)
    for observation in expected:
        observation.knowledge_sent = batch.knowledge_sent
    assert any(o.target_ids for o in expected)
    assert any(o.robot_xy for o in expected)  # something is sensed
    wire = serialize_message(batch_convert.observation_batch_to_ros(batch))
    back = batch_convert.observation_batch_from_ros(deserialize_message(wire, ros.ObservationBatch))
    assert back.check(batch.n_robots) == ""
    assert back.knowledge_sent.tolist() == batch.knowledge_sent
    got = back.observations()
    assert got == expected
    assert all(type(v) is float for o in got for v in (o.x, *o.target_xy, *o.robot_xy))
    assert back.observations([3, 1]) == [expected[3], expected[1]]


def test_a_batch_whose_arrays_do_not_fit_is_named():
    runner = walked_world(10)
    batch = runner.sense(10, 0)
    n = batch.n_robots
    assert batch.check(n) == ""
    assert "per-robot" in batch.check(n + 1)
    batch.target_offsets = batch.target_offsets[:-1]
    assert "target_offsets" in batch.check(n)


def test_command_batch_round_trip_and_hello():
    commands = [Command(12, 0.25 * i, -math.pi / (i + 1), i % 3, i - 1, i) for i in range(4)]
    batch = CommandBatch.of(12, "agents_3_6", [3, 4, 5, 6], commands)

    def crossed(b: CommandBatch) -> CommandBatch:
        wire = serialize_message(batch_convert.command_batch_to_ros(b))
        return batch_convert.command_batch_from_ros(deserialize_message(wire, ros.CommandBatch))

    back = crossed(batch)
    assert back.check() == ""
    assert back.robots == [3, 4, 5, 6]
    assert back.host == "agents_3_6"
    assert back.commands() == commands
    hello = crossed(CommandBatch.hello("agents_0_2", [0, 1, 2], [3, 3, 2]))
    assert hello.is_hello
    assert hello.check() == ""
    assert hello.robots == [0, 1, 2]
    assert hello.commands() == []
    assert list(hello.knowledge_sent) == [3, 3, 2]  # in a hello: the readers each robot's writers matched
    hello.knowledge_sent = [3]
    assert "differ in length" in hello.check()
    short = crossed(batch)
    short.linear = short.linear[:2]
    assert "differ in length" in short.check()


def test_a_batchs_step_is_read_from_its_bytes():
    """A host drops a replay by the step in its bytes, before its code is checked (issue 27, item 5)."""
    runner = walked_world(5)
    for step in (0, 7, 2**32 - 1):
        batch = runner.sense(5, 0)
        batch.step = step
        wire = serialize_message(batch_convert.observation_batch_to_ros(batch))
        assert batch_convert.step_of_serialised(wire) == step
    commands = CommandBatch.of(123, "agents_0_4", [0], [Command(123, 0.5, 0.0)])
    assert batch_convert.step_of_serialised(serialize_message(batch_convert.command_batch_to_ros(commands))) == 123
    assert batch_convert.step_of_serialised(wire[:23]) is None  # shorter than the step
    assert batch_convert.step_of_serialised(b"\x00\x00" + wire[2:]) is None  # big-endian CDR: not read
