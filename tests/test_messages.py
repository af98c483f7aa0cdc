"""The core's message dataclasses mirror the .msg files, and both backends carry them whole (issue 12 bugs 1, 3)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from ephem_core import batch
from ephem_core import messages as core

ROOT = Path(__file__).resolve().parents[1]
MSG_DIR = ROOT / "src" / "ephem_interfaces" / "msg"
# Command's geometry_msgs/Twist velocity is two floats in the core (a unicycle).
RENAMED = {("Command", "velocity"): ("linear", "angular")}


def msg_field_names(path: Path) -> list[str]:
    names = []
    for line in path.read_text().splitlines():
        parts = line.split("#", 1)[0].split()
        if len(parts) >= 2 and "=" not in parts[1]:  # not blank, a comment or a constant
            names.append(parts[1])
    return names


# TrialStatus: the world's signed end-of-trial text (ephem_core.integrity.trial_end_text). It reaches
# neither a brain nor the world core, so it has no core dataclass; nor has TrialConfig, the world's
# configuration (TrialSpec).
SHELL_ONLY = {"TrialConfig", "TrialStatus"}


@pytest.mark.parametrize("msg", sorted(p.stem for p in MSG_DIR.glob("*.msg") if p.stem not in SHELL_ONLY))
def test_dataclass_has_every_field_of_its_msg(msg):
    cls = getattr(core, msg, None) or getattr(batch, msg)  # the batch transport's in ephem_core.batch
    expected: list[str] = []
    for name in msg_field_names(MSG_DIR / f"{msg}.msg"):
        if name != "mac":  # the wire's authentication code: ROS shell only (ephem_core.ros.auth)
            expected += RENAMED.get((msg, name), (name,))
    assert sorted(f.name for f in dataclasses.fields(cls)) == sorted(expected)


def test_every_msg_has_a_dataclass():
    assert sorted(p.stem for p in MSG_DIR.glob("*.msg") if p.stem not in SHELL_ONLY) == sorted(
        ["Command", "CommandBatch", "KnowledgeQuery", "KnowledgeResponse", "KnowledgeState", "Observation",
         "ObservationBatch", "WorldEvent", "WorldState"])


LONG_REASON = "bad subtree: unknown behaviour " + "'x" * 400 + "' (at position 9)"
SAMPLES = [
    core.Observation(step=3, knowledge_expected=2, x=1.5, y=2.5, theta=0.25, carrying=4, carrying_colour=1,
                     target_ids=[7, 8], target_colours=[0, 3], target_xy=[1.0, 2.0, 3.0, 4.0],
                     robot_xy=[5.0, 6.0], knowledge_sent=[0, 2, 0]),
    core.Command(step=3, linear=0.5, angular=-0.25, action=core.ACTION_PICK, target_id=7, knowledge_sent=1,
                 states_published=5),
    core.KnowledgeQuery(3, 1, 9, "robot_1", 1.0, 2.0, core.BLUE),
    core.KnowledgeResponse(3, 2, 9, "robot_2", "robot_1", 1.5, 2.5, core.BLUE, "ephem/1 x"),
    core.KnowledgeState(step=3, robot="robot_1", kind="I", innate_mask=0, learned_mask=0b1000,
                        learned_at=[-1, -1, -1, 3], event="reject", event_colour=3, reason=LONG_REASON,
                        queries_sent=1, responses_sent=0, grafted=1, forgotten=0, evicted=0, rejected=1,
                        duplicates=0),
    core.WorldEvent(3, core.DELIVERY, robot=1, target=7, colour=1),
    core.WorldState(step=3, robot_pose=[1.0, 2.0, 0.5], carrying=[-1], target_xy=[1.0, 2.0],
                    target_colours=[2], target_status=[0], delivered=[0, 1, 0, 0]),
]


@pytest.mark.parametrize("message", SAMPLES, ids=lambda m: type(m).__name__)
def test_ros_conversion_is_lossless(message):
    """What the ROS backend sends is what inproc hands over: every field, a long reject reason too."""
    convert = pytest.importorskip("ephem_core.ros.convert")
    to_ros, from_ros = {
        core.Observation: (convert.observation_to_ros, convert.observation_from_ros),
        core.Command: (convert.command_to_ros, convert.command_from_ros),
        core.KnowledgeQuery: (convert.query_to_ros, convert.query_from_ros),
        core.KnowledgeResponse: (convert.response_to_ros, convert.response_from_ros),
        core.KnowledgeState: (convert.state_to_ros, convert.state_from_ros),
        core.WorldEvent: (convert.event_to_ros, convert.event_from_ros),
        core.WorldState: (convert.world_state_to_ros, convert.world_state_from_ros),
    }[type(message)]
    assert from_ros(to_ros(message)) == message


def test_an_observation_is_recorded_and_read_back(tmp_path):
    from ephem_analysis.bags import BagWriter, iter_messages

    observation = SAMPLES[0]
    with BagWriter(tmp_path / "bag", {}) as writer:
        writer.write("/robot_0/observation", observation.step, observation)
    read = [(topic, message) for topic, _, message in iter_messages(tmp_path / "bag")]
    assert read == [("/robot_0/observation", observation)]


def test_a_dataclass_out_of_step_with_its_msg_is_a_bag_error(monkeypatch):
    """Not an AttributeError from deep inside the writer: a BagError naming the type and the field."""
    from ephem_analysis.bags import types
    from ephem_core.errors import BagError

    @dataclasses.dataclass
    class OldObservation:  # the Observation of before the fix, without knowledge_sent
        step: int = 0
        knowledge_expected: int = 0
        x: float = 0.0
        y: float = 0.0
        theta: float = 0.0
        carrying: int = -1
        carrying_colour: int = 255
        target_ids: list[int] = dataclasses.field(default_factory=list)
        target_colours: list[int] = dataclasses.field(default_factory=list)
        target_xy: list[float] = dataclasses.field(default_factory=list)
        robot_xy: list[float] = dataclasses.field(default_factory=list)

    monkeypatch.setitem(types.DATACLASS_TYPES, OldObservation, types.DATACLASS_TYPES[core.Observation])
    with pytest.raises(BagError, match="cannot record a OldObservation as .*Observation: it has no field 'knowledge_sent'"):
        types.to_ros(OldObservation(), 10_000_000)
