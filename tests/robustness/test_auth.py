"""The per-trial authentication code and the size check (issue 15, items 6, 8, 11): unit tests, no DDS.

A message is refused, before it is deserialised, when it is larger than a
genuine one can be, shorter than its header, or its code is not the trial
key's over this topic and these bytes (docs/robustness.md, "Authentication").
"""

from __future__ import annotations

import pytest

pytest.importorskip("rclpy")

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from ephem_core.errors import ConfigError  # noqa: E402
from ephem_core.ros import auth  # noqa: E402
from ephem_core import trial_key as tk  # noqa: E402
from ephem_core.validation import MAX_SUBTREE  # noqa: E402
from ephem_interfaces import msg as ros  # noqa: E402

KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))
QUERY = b"/knowledge/query"
RESPONSE = b"/knowledge/response"
NAMES = [f"robot_{i}" for i in range(10)]


def response(responder="robot_3", subtree="ephem/1 seq(sense(colour=R),fetch(colour=R,reach=0.25))", step=7):
    return ros.KnowledgeResponse(step=step, seq=1, query_id=4, responder=responder, asker="robot_1", x=1.0, y=2.0,
                                 colour=0, subtree=subtree)


def signed(message, topic=RESPONSE, key=KEY) -> bytes:
    return tk.sign(key, topic, serialize_message(message))


@pytest.mark.parametrize("msg_type", ["Command", "CommandBatch", "KnowledgeQuery", "KnowledgeResponse",
                                      "KnowledgeState", "Observation", "ObservationBatch", "WorldEvent",
                                      "WorldState"])
def test_the_code_sits_right_after_the_cdr_header(msg_type):
    """``mac`` is every message's first field: bytes 4..19 of its CDR, whatever the rest holds."""
    message = getattr(ros, msg_type)()
    message.mac = list(range(200, 216))
    data = serialize_message(message)
    assert data[:2] in (b"\x00\x01", b"\x00\x00")  # CDR little-endian (or big-endian) encapsulation
    assert data[tk.MAC_START:tk.MAC_END] == bytes(range(200, 216))
    # And a signed message deserialises with its code in that field.
    back = deserialize_message(tk.sign(KEY, b"/t", data), getattr(ros, msg_type))
    assert bytes(back.mac) == tk.mac_of(KEY, b"/t", tk.padded(data)) == tk.mac_of(KEY, b"/t", data)


def test_a_genuine_message_passes_and_reads_back():
    data = signed(response())
    assert tk.problem(KEY, RESPONSE, data) == ""
    back = deserialize_message(data, ros.KnowledgeResponse)
    assert (back.responder, back.step, back.subtree) == ("robot_3", 7, response().subtree)


def test_forgeries_are_refused():
    genuine = signed(response())
    # No code (a rogue without the key publishes zeros), a wrong key, one flipped bit anywhere.
    assert tk.problem(KEY, RESPONSE, serialize_message(response())) == tk.BAD_MAC
    assert tk.problem(KEY, RESPONSE, signed(response(), key=OTHER_KEY)) == tk.BAD_MAC
    for at in (0, 3, tk.MAC_START, tk.MAC_END - 1, tk.MAC_END, len(genuine) - 1):
        flipped = bytearray(genuine)
        flipped[at] ^= 0x01
        assert tk.problem(KEY, RESPONSE, bytes(flipped)) == tk.BAD_MAC, at
    # Truncated: by its last byte that is not zero, and to less than the header plus the code.
    assert tk.problem(KEY, RESPONSE, genuine.rstrip(b"\0")[:-1]) == tk.BAD_MAC
    assert tk.problem(KEY, RESPONSE, genuine[:tk.MAC_END - 1]) == tk.TRUNCATED
    assert tk.problem(None, RESPONSE, b"") == tk.TRUNCATED


def test_the_code_does_not_depend_on_how_a_transport_pads_the_payload():
    """Issue 24, defect 4: the code assumed Fast DDS's 4-byte padding; another path refused every message."""
    for message in (response(), ros.KnowledgeQuery(asker="robot_12345")):
        data = serialize_message(message)
        signed_bytes = tk.sign(KEY, RESPONSE, data)
        for wire in (signed_bytes, tk.padded(signed_bytes), signed_bytes + bytes(8)):
            assert tk.problem(KEY, RESPONSE, wire) == "", len(wire)
            assert deserialize_message(wire, type(message)) == deserialize_message(signed_bytes, type(message))
        assert tk.problem(KEY, RESPONSE, signed_bytes + b"\x01") == tk.BAD_MAC  # a byte that is not padding


def test_a_genuine_message_replayed_for_another_sender_or_topic_is_refused():
    """The code covers the sender's name and the topic: robot_3's answer cannot become robot_4's."""
    genuine = signed(response("robot_3"))
    renamed = bytearray(genuine)
    at = genuine.index(b"robot_3")
    renamed[at:at + 7] = b"robot_4"
    assert deserialize_message(bytes(renamed), ros.KnowledgeResponse).responder == "robot_4"
    assert tk.problem(KEY, RESPONSE, bytes(renamed)) == tk.BAD_MAC
    # A robot's command is bound to its own command topic (the message names no robot).
    command = tk.sign(KEY, b"/robot_3/command", serialize_message(ros.Command(step=5)))
    assert tk.problem(KEY, b"/robot_3/command", command) == ""
    assert tk.problem(KEY, b"/robot_8/command", command) == tk.BAD_MAC
    # The same bytes again pass (a replay is the genuine message: the lockstep's own rules refuse it).
    assert tk.problem(KEY, RESPONSE, genuine) == ""


def test_oversized_knowledge_is_refused_before_the_code():
    query_limit, response_limit = auth.knowledge_size_limits(NAMES)
    largest = response("robot_9", "x" * MAX_SUBTREE)
    assert len(tk.padded(serialize_message(largest))) == response_limit
    assert tk.problem(KEY, RESPONSE, signed(largest), response_limit) == ""
    # (Up to 3 characters more fit in the wire's padding: the agent's character count refuses those.)
    one_more = signed(response("robot_9", "x" * (MAX_SUBTREE + 4)))
    assert tk.problem(KEY, RESPONSE, one_more, response_limit) == tk.OVERSIZED
    big = serialize_message(response(subtree="x" * (1 << 20)))  # the flood's 1 MB string, no code at all
    assert tk.problem(KEY, RESPONSE, big, response_limit) == tk.OVERSIZED
    assert tk.problem(None, RESPONSE, big, response_limit) == tk.OVERSIZED  # unauthenticated too
    long_name = ros.KnowledgeQuery(asker="robot_" + "9" * 40)
    assert len(serialize_message(long_name)) > query_limit
    assert query_limit == len(tk.padded(serialize_message(ros.KnowledgeQuery(asker="robot_9"))))


def test_without_a_key_nothing_is_checked_but_the_size():
    assert tk.problem(None, RESPONSE, serialize_message(response())) == ""


def test_keys_from_the_environment():
    assert tk.key_from_env({}) is None
    assert tk.key_from_env({tk.KEY_ENV: " "}) is None
    assert tk.key_from_env({tk.KEY_ENV: KEY.hex()}) == KEY
    for bad in ("zz" * 32, KEY.hex()[:-2], KEY.hex() + "00"):
        with pytest.raises(ConfigError, match=tk.KEY_ENV):
            tk.key_from_env({tk.KEY_ENV: bad})
    assert len(tk.new_key()) == 32
    assert tk.new_key() != tk.new_key()


def test_the_verdict_says_whether_the_trial_was_authenticated():
    from ephem_core.integrity import TrialAudit, Verdict, merge
    from ephem_core.messages import KnowledgeState

    spawn = KnowledgeState(0, "robot_0", "I", 0, 0, [-1] * 4, "spawn", 255, "", 0, 0, 0, 0, 0, 0, 0)
    live = TrialAudit(2, ["robot_0"], state_period=1)
    live.authentication = "unauthenticated"
    for step in (0, 1):
        live.clock(step)
        live.world_state(step)
    live.knowledge_state(spawn)
    recorded = Verdict.from_dict(live.verdict().to_dict())  # what the recorder writes into the bag
    assert recorded.authentication == "unauthenticated"
    assert recorded.clean
    def reader() -> TrialAudit:  # what read_bag recomputes from the messages
        audit = TrialAudit(2, ["robot_0"], state_period=1)
        for step in (0, 1):
            audit.clock(step)
            audit.world_state(step)
        audit.knowledge_state(spawn)
        return audit

    assert merge(recorded, reader()).authentication == "unauthenticated"
    assert merge(None, reader()).authentication == ""  # an inproc bag, or one from before the key
    assert "authentication" not in reader().verdict().to_dict()


def test_the_commands_the_world_refused_are_in_the_verdict():
    """The world announces its refusals with the end of the trial; the recorder's verdict keeps them."""
    from ephem_core.integrity import TrialAudit, Verdict, merge, parse_trial_end, trial_end_text

    text = trial_end_text(2, 0, 2, refused_commands={tk.BAD_MAC: 7})
    end = parse_trial_end(text, 2)
    assert end is not None
    assert end["refused_commands"] == {tk.BAD_MAC: 7}
    assert "refused_commands" not in parse_trial_end(trial_end_text(2, 0, 2, refused_commands={}), 2)
    live = TrialAudit(2, ["robot_0"], state_period=1)
    for step in (0, 1):
        live.clock(step)
        live.world_state(step)
    live.end = end
    recorded = Verdict.from_dict(live.verdict().to_dict())
    assert recorded.perturbed
    assert f"commands refused by the world: 7 ({tk.BAD_MAC}: 7)" in recorded.reasons
    reader = TrialAudit(2, ["robot_0"], state_period=1)
    for step in (0, 1):
        reader.clock(step)
        reader.world_state(step)
    assert merge(recorded, reader).counts["refused_by_world"] == {tk.BAD_MAC: 7}
