"""The learning modes (brain.learning_mode), each rule through ``Brain.step`` only.

The scene of most tests: robot_1 (I) asks for red at step 0, robot_0 (M)
answers at step 1, and robot_2 (I) stands within range of that answer but
asked nothing. What robot_1 and robot_2 do with the answer at step 2 is the
mode's rule.
"""

from __future__ import annotations

import pytest

from agent_helpers import Bus, config, handler_string, observe
from ephem_agent.buffer import OverheardBuffer
from ephem_agent.codec import parse
from ephem_core.config.brain import BrainConfig
from ephem_core.config.params import build
from ephem_core.errors import ConfigError
from ephem_core.messages import (
    ACTION_DROP,
    ACTION_PICK,
    BLUE,
    GREEN,
    RED,
    KnowledgeQuery,
    KnowledgeResponse,
)

POSITIONS = {"robot_0": (12.0, 10.0), "robot_1": (10.0, 10.0), "robot_2": (11.0, 11.0), "robot_3": (3.0, 3.0),
             "robot_4": (11.5, 9.0)}
RED_TARGET = (7, RED, 10.0, 13.0)  # 3 m from robot_1, in sight (sensing is the world's; the brain sees the list)


def scene(brains, mode, names=("robot_0", "robot_1", "robot_2"), **changes):
    cfg = config(learning_mode=mode, **changes)
    kinds = {"robot_0": "M"}
    made = [brains(name, kinds.get(name, "I"), cfg) for name in names]
    return made, Bus(made)


def still(sights=None):
    """Every robot at its place; ``sights`` maps a name to (step -> targets) or to targets."""
    sights = sights or {}

    def observations(brain, k):
        x, y = POSITIONS[brain.name]
        seen = sights.get(brain.name, [])
        seen = seen(k) if callable(seen) else seen
        return observe(k, x, y, targets=seen)

    return observations


def events(bus, name):
    return [(s.step, s.event, s.event_colour, s.reason) for s in bus.states[name] if s.event != "spawn"]


def run(bus, steps, observations):
    for k in steps:
        bus.step(k, observations)


# ------------------------------------------------------------------ config


def test_learning_mode_defaults_to_qru_and_sharing_false_is_none():
    assert BrainConfig().learning_mode == "qru"
    assert BrainConfig(sharing=False).learning_mode == "none"
    none = build(BrainConfig, {"learning_mode": "none"}, "brain")
    assert none.sharing is False
    assert none == BrainConfig(sharing=False)
    assert build(BrainConfig, {"learning_mode": "ebu", "buffer_size": 3}, "brain").buffer_size == 3


@pytest.mark.parametrize(("values", "message"), [
    ({"learning_mode": "qrx"}, "brain.learning_mode: must be one of none, qra, qru, eu, ebu, got 'qrx'"),
    ({"sharing": False}, "brain.sharing: unknown parameter (it follows brain.learning_mode: set that instead)"),
    ({"buffer_size": 0}, "brain.buffer_size: must be >= 1"),
    ({"buffer_duration": -5}, "brain.buffer_duration: must be >= 1"),
])
def test_bad_learning_settings_are_named(values, message):
    with pytest.raises(ConfigError, match="^" + message.replace("(", r"\(").replace(")", r"\)")):
        build(BrainConfig, values, "brain")


# ------------------------------------------------------------------ none


def test_none_asks_nothing_and_answers_nothing(brains):
    (m, i, _), bus = scene(brains, "none")
    run(bus, range(5), still({"robot_1": [RED_TARGET]}))
    assert bus.sent == []
    assert i.known == set()
    assert m.counts["responses_sent"] == i.counts["queries_sent"] == 0


# ------------------------------------------------------------------ qru: the baseline the others change


def test_qru_the_asker_grafts_directly_and_the_bystander_learns_nothing(brains):
    (m, i, bystander), bus = scene(brains, "qru")
    run(bus, range(4), still({"robot_1": [RED_TARGET]}))
    assert events(bus, "robot_1") == [(2, "graft", RED, "direct")]
    assert i.counts["learned_direct"] == i.counts["grafted"] == 1
    assert events(bus, "robot_2") == []
    assert bystander.known == set()
    last = bus.states["robot_1"][-1]
    assert (last.learned_direct, last.learned_passive, last.learned_buffered, last.buffer_mask) == (1, 0, 0, 0)


# ------------------------------------------------------------------ qra


def qra_carry(brain_names=("robot_0", "robot_1")):
    """robot_1 sees red until step 5, picks it (carries from 6), drops it at its zone at step 9."""
    def sights(k):
        return [RED_TARGET] if k <= 5 else []

    def observations(brain, k):
        x, y = POSITIONS[brain.name]
        if brain.name != "robot_1":
            return observe(k, x, y)
        if 6 <= k <= 9:
            zx, zy = brain.ctx.arena.zone_centre(RED)
            return observe(k, zx, zy, carrying=7, carrying_colour=RED)
        return observe(k, x, y, targets=sights(k))

    return observations


def test_qra_borrows_for_the_encounter_and_drops_after_delivering(brains):
    (m, i), bus = scene(brains, "qra", names=("robot_0", "robot_1"))
    observations = qra_carry()
    run(bus, range(3), observations)
    assert events(bus, "robot_1") == [(2, "borrow", RED, "")]
    assert RED in i.known
    assert i.strings[RED] == m.strings[RED]  # it acts on the answer ...
    assert bus.states["robot_1"][-1].learned_mask == 0  # ... but learns nothing: Knowledge% stays innate
    assert bus.commands["robot_1"][-1].linear > 0  # fetching the red target
    run(bus, range(3, 10), observations)
    assert bus.commands["robot_1"][-1].action == ACTION_DROP  # delivered at step 9, still borrowed
    assert RED in i.known
    run(bus, [10, 11], observations)
    assert events(bus, "robot_1") == [(2, "borrow", RED, ""), (10, "release", RED, "")]
    assert RED not in i.known
    assert i.strings == {}
    assert i.knowledge.children == []
    assert all(s.learned_mask == 0 for s in bus.states["robot_1"])
    assert (i.counts["borrowed"], i.counts["released"], i.counts["grafted"]) == (1, 1, 0)


def test_qra_gives_up_when_the_colour_is_out_of_sight_before_a_pick(brains):
    (m, i), bus = scene(brains, "qra", names=("robot_0", "robot_1"))
    run(bus, range(4), still({"robot_1": lambda k: [RED_TARGET] if k <= 2 else []}))
    assert events(bus, "robot_1") == [(2, "borrow", RED, ""), (3, "release", RED, "")]
    # Met again later: it asks again (nothing was kept).
    bus.step(4, still({"robot_1": [RED_TARGET]}))
    assert [q.colour for q in bus.pending if isinstance(q, KnowledgeQuery) and q.asker == "robot_1"] == [RED]


def test_qra_keeps_the_borrowing_while_the_target_is_in_sight_and_never_passes_it_on(brains):
    (m, i, other), bus = scene(brains, "qra", names=("robot_0", "robot_1", "robot_3"))
    # robot_3 asks robot_1 (robot_0 is out of its range) while robot_1 holds a borrowed red subtree.
    POSITIONS_NEAR = dict(POSITIONS, robot_3=(9.0, 7.0), robot_0=(14.0, 10.0))

    def observations(brain, k):
        x, y = POSITIONS_NEAR[brain.name]
        seen = [RED_TARGET] if brain.name == "robot_1" or (brain.name == "robot_3" and k >= 3) else []
        return observe(k, x, y, targets=seen)

    run(bus, range(8), observations)
    assert events(bus, "robot_1") == [(2, "borrow", RED, "")]
    asked = [q for q in bus.sent if isinstance(q, KnowledgeQuery) and q.asker == "robot_3"]
    assert asked
    assert not [r for r in bus.sent if isinstance(r, KnowledgeResponse) and r.responder == "robot_1"]


# ------------------------------------------------------------------ eu


def test_eu_a_bystander_in_range_grafts_the_overheard_answer_as_passive_learning(brains):
    (m, i, bystander), bus = scene(brains, "eu")
    run(bus, range(4), still({"robot_1": [RED_TARGET]}))
    assert events(bus, "robot_1") == [(2, "graft", RED, "direct")]
    assert events(bus, "robot_2") == [(2, "graft", RED, "passive")]
    assert bystander.strings[RED] == m.strings[RED]
    assert bystander.memory.held[RED].grafted_at == 2
    assert (bystander.counts["learned_passive"], bystander.counts["learned_direct"], bystander.counts["grafted"]) == (1, 0, 1)
    assert bystander.counts["queries_sent"] == 0


def test_eu_out_of_range_or_knowing_the_colour_learns_nothing(brains):
    cfg = config(learning_mode="eu", comm_range=2.5)
    m, i = brains("robot_0", "M", cfg), brains("robot_1", "I", cfg)
    far = brains("robot_3", "I", cfg)  # 9.8 m from robot_0
    knower = brains("robot_2", "R", cfg)  # knows red innately
    bus = Bus([m, i, knower, far])
    run(bus, range(4), still({"robot_1": [RED_TARGET]}))
    assert events(bus, "robot_3") == []
    assert far.known == set()
    assert events(bus, "robot_2") == []
    assert knower.counts["duplicates"] == 0


def test_eu_memory_size_applies_to_passive_learning_without_a_reject(brains):
    (m, i, bystander), bus = scene(brains, "eu", memory_size=1, eviction="reject", ask_when_full=True)
    bystander_first = still({"robot_1": [RED_TARGET]})
    run(bus, range(4), bystander_first)
    assert bystander.known == {RED}
    # Now robot_1 (holding red, size 1, reject) cannot take green; the bystander may not either.
    run(bus, range(4, 8), still({"robot_1": [(8, GREEN, 10.0, 13.0)]}))
    assert GREEN not in bystander.known
    assert bystander.counts["rejected"] == 0
    assert i.counts["rejected"] == 1  # the asker's own answer is refused, and that is an event


def test_eu_passive_knowledge_is_forgotten_after_the_memory_duration(brains):
    (m, i, bystander), bus = scene(brains, "eu", memory_duration=100, check_period=10)
    run(bus, range(4), still({"robot_1": [RED_TARGET]}))
    assert RED in bystander.known
    _, _, states = bystander.step(observe(110, *POSITIONS["robot_2"]), [])
    assert [(s.event, s.event_colour) for s in states] == [("forget", RED)]


def test_eu_an_open_query_closes_when_the_colour_is_overheard(brains):
    (m, i, bystander), bus = scene(brains, "eu")
    # Both ask for red at step 0; robot_0 answers both at step 1 (robot_1's answer first, seq 1).
    # In canonical order robot_2 hears robot_1's answer first: it grafts that one (passive) and
    # its query closes, so its own answer, right after, is a late answer: ignored, not counted.
    run(bus, range(3), still({"robot_1": [RED_TARGET], "robot_2": [RED_TARGET]}))
    answers = [(r.seq, r.asker) for r in bus.sent if isinstance(r, KnowledgeResponse)]
    assert answers == [(1, "robot_1"), (2, "robot_2")]
    assert events(bus, "robot_2") == [(2, "graft", RED, "passive")]
    assert bystander.queries == {}
    assert bystander.counts["grafted"] == 1
    assert bystander.counts["rejected"] == 0


# ------------------------------------------------------------------ ebu


def test_ebu_buffers_an_overheard_answer_and_grafts_it_on_meeting_the_colour_without_asking(brains):
    (m, i, bystander), bus = scene(brains, "ebu")
    run(bus, range(4), still({"robot_1": [RED_TARGET]}))
    assert events(bus, "robot_2") == [(2, "buffer", RED, "")]
    assert bystander.known == set()
    assert bus.states["robot_2"][-1].buffer_mask == 1 << RED
    assert bus.states["robot_2"][-1].learned_mask == 0  # buffered is not known
    sent = bus.step(4, still({"robot_2": [(9, RED, 11.0, 12.0)]}))
    assert events(bus, "robot_2")[-1] == (4, "graft", RED, "buffered")
    assert not [q for q in sent if isinstance(q, KnowledgeQuery) and q.asker == "robot_2"]
    last = bus.states["robot_2"][-1]
    assert (last.learned_buffered, last.learned_passive, last.learned_direct, last.overheard) == (1, 0, 0, 1)
    assert last.buffer_mask == 0
    assert last.learned_mask == 1 << RED
    assert bystander.strings[RED] == m.strings[RED]
    # The graft comes after the tick of step 4; the next tick fetches.
    bus.step(5, still({"robot_2": [(9, RED, 11.0, 11.2)]}))
    assert bus.commands["robot_2"][-1].action == ACTION_PICK


def test_ebu_asks_as_qru_for_a_colour_not_in_its_buffer(brains):
    (m, i, bystander), bus = scene(brains, "ebu")
    run(bus, range(4), still({"robot_1": [RED_TARGET]}))
    sent = bus.step(4, still({"robot_2": [(9, GREEN, 11.0, 12.0)]}))
    assert [(q.asker, q.colour) for q in sent if isinstance(q, KnowledgeQuery)] == [("robot_2", GREEN)]
    run(bus, [5, 6], still())
    assert events(bus, "robot_2")[-1] == (6, "graft", GREEN, "direct")
    assert bus.states["robot_2"][-1].buffer_mask == 1 << RED  # red still buffered


def test_ebu_buffer_entries_expire_after_the_buffer_duration(brains):
    (m, i, bystander), bus = scene(brains, "ebu", buffer_duration=50, check_period=10)
    run(bus, range(4), still({"robot_1": [RED_TARGET]}))
    for k in (10, 20, 30, 40, 50):
        _, _, states = bystander.step(observe(k, *POSITIONS["robot_2"]), [])
        assert states == [], k  # heard at 2: 48 old at step 50
    _, _, states = bystander.step(observe(60, *POSITIONS["robot_2"]), [])
    assert [(s.event, s.event_colour, s.buffer_mask, s.buffer_dropped) for s in states] == [
        ("buffer_expire", RED, 0, 1)]
    _, outbox, _ = bystander.step(observe(61, *POSITIONS["robot_2"], targets=[(9, RED, 11.0, 12.0)]), [])
    assert [(q.colour) for q in outbox] == [RED]  # gone: it asks


def test_ebu_full_buffer_evicts_the_oldest_or_refuses_under_reject(brains):
    for policy, expected_mask, expected_events in [
        ("oldest", 1 << GREEN | 1 << BLUE, ["buffer", "buffer", "buffer_evict", "buffer"]),
        ("reject", 1 << RED | 1 << GREEN, ["buffer", "buffer"]),
    ]:
        cfg = config(learning_mode="ebu", buffer_size=2, eviction=policy)
        bystander = brains(f"robot_{2 if policy == 'oldest' else 4}", "I", cfg)
        states = []
        for k, colour in enumerate((RED, GREEN, BLUE), start=1):
            heard = KnowledgeResponse(k - 1, 1, 1, "robot_0", "robot_1", 11.0, 11.0, colour, handler_string(colour))
            states += bystander.step(observe(k, 11.0, 11.0), [heard])[2]
        assert [s.event for s in states if s.event != "spawn"] == expected_events, policy
        assert states[-1].buffer_mask == expected_mask, policy
        if policy == "oldest":
            assert [s.event_colour for s in states if s.event == "buffer_evict"] == [RED]


def test_ebu_bad_overheard_strings_are_rejected_and_not_buffered(brains):
    bystander = brains("robot_2", "I", config(learning_mode="ebu"))
    heard = KnowledgeResponse(0, 1, 1, "robot_0", "robot_1", 11.0, 11.0, RED, handler_string(GREEN))
    _, _, states = bystander.step(observe(1, 11.0, 11.0), [heard])
    assert [(s.event, s.reason[:30]) for s in states[1:]] == [("reject", "bad subtree (overheard): subtr")]
    assert states[-1].buffer_mask == 0


# ------------------------------------------------------------------ the buffer on its own


def test_buffer_one_entry_per_colour_first_kept():
    buffer = OverheardBuffer(duration=100, size=None)
    node = parse(handler_string(RED))
    assert buffer.decide(RED).stored
    buffer.put(RED, node, 5)
    assert not buffer.decide(RED).stored
    assert buffer.mask == 1
    assert len(buffer) == 1
    assert buffer.take(RED).heard_at == 5
    assert buffer.take(RED) is None
    assert buffer.mask == 0


def test_buffer_expiry_only_at_check_steps_and_strictly_older():
    buffer = OverheardBuffer(duration=100, size=4, check_period=10)
    buffer.put(RED, parse(handler_string(RED)), 0)
    buffer.put(GREEN, parse(handler_string(GREEN)), 5)
    assert buffer.expired(100) == []  # 100 old, not more
    assert buffer.expired(101) == []  # not a check step
    assert buffer.expired(110) == [RED, GREEN]
    unlimited = OverheardBuffer(duration=None, size=None)
    unlimited.put(RED, parse(handler_string(RED)), 0)
    assert unlimited.expired(10**9 // 100 * 100) == []
    assert RED in unlimited


@pytest.mark.parametrize(("policy", "victim"), [("oldest", GREEN), ("lru", GREEN), ("reject", None)])
def test_buffer_size_and_policy(policy, victim):
    buffer = OverheardBuffer(duration=None, size=2, policy=policy)
    buffer.put(RED, parse(handler_string(RED)), 7)
    buffer.put(GREEN, parse(handler_string(GREEN)), 3)
    offer = buffer.decide(BLUE)
    assert offer.stored == (victim is not None)
    assert offer.evicted == victim


def _second_asker_scene(brains, mode, **changes):
    """robot_1 asks red at 0; robot_4 (knows red) asks green at 4; robot_2 overhears both answers.

    With memory_size 2, robot_2 (a B robot: blue innate) has one learned slot.
    """
    cfg = config(learning_mode=mode, memory_size=2, **changes)
    made = [brains("robot_0", "M", cfg), brains("robot_1", "I", cfg), brains("robot_2", "B", cfg),
            brains("robot_4", "R", cfg)]
    places = dict(POSITIONS, robot_4=(11.5, 9.0))

    def observations(brain, k):
        x, y = places[brain.name]
        seen = {"robot_1": [RED_TARGET] if k < 4 else [], "robot_4": [(8, GREEN, 11.5, 12.0)] if k >= 4 else []}
        return observe(k, x, y, targets=seen.get(brain.name, []))

    return made, Bus(made), observations


def test_eu_a_full_memory_takes_no_overheard_subtree_it_would_have_to_evict_for(brains):
    (m, i, bystander, other), bus, observations = _second_asker_scene(brains, "eu")
    run(bus, range(8), observations)
    assert events(bus, "robot_2") == [(2, "graft", RED, "passive")]  # green overheard at 6: no room
    assert events(bus, "robot_4") == [(6, "graft", GREEN, "direct")]
    assert bystander.counts["evicted"] == 0
    assert bystander.known == {RED, BLUE}


def test_ebu_a_full_memory_keeps_the_entry_buffered_and_does_not_ask(brains):
    (m, i, bystander, other), bus, observations = _second_asker_scene(brains, "ebu")
    run(bus, range(8), observations)
    assert [e[1:3] for e in events(bus, "robot_2")] == [("buffer", RED), ("buffer", GREEN)]
    # Red met: grafted from the buffer (a free slot). Green met: memory full, so it stays buffered, unasked.
    sent = bus.step(8, still({"robot_2": [(9, RED, 11.0, 12.0)]}))
    assert events(bus, "robot_2")[-1] == (8, "graft", RED, "buffered")
    sent = bus.step(9, still({"robot_2": [(10, GREEN, 11.0, 12.0)]}))
    assert not [q for q in sent if isinstance(q, KnowledgeQuery) and q.asker == "robot_2"]
    assert bus.states["robot_2"][-1].buffer_mask == 1 << GREEN
    assert bystander.known == {RED, BLUE}
