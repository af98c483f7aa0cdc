"""Knowledge exchange between brains, stepped through the brain API only.

The test is the bus: every message a brain outputs at step k is the inbox of
every brain at step k+1 (the brains themselves apply the range rule and the
canonical order).
"""

from __future__ import annotations

import pytest

from agent_helpers import Bus, config, handler_string, observe, response_to
from ephem_agent.codec import parse
from ephem_core.messages import (
    ACTION_PICK,
    BLUE,
    GREEN,
    RED,
    YELLOW,
    KnowledgeQuery,
    KnowledgeResponse,
    canonical_order,
    robot_sort_key,
)
from ephem_agent.subtree import handled_colour, subtree_hash


def queries(messages, colour=None):
    return [m for m in messages if isinstance(m, KnowledgeQuery) and (colour is None or m.colour == colour)]


def responses(messages):
    return [m for m in messages if isinstance(m, KnowledgeResponse)]


def placed(positions, sights=None):
    """Observations: each robot at a fixed place; ``sights`` maps a name to its visible targets."""
    sights = sights or {}

    def observations(brain, k):
        x, y = positions[brain.name]
        return observe(k, x, y, targets=sights.get(brain.name, []))

    return observations


# ------------------------------------------------------------------ the exchange


def test_i_robot_ends_holding_exactly_what_the_m_robot_serialised(brains):
    # The M robot's subtrees differ from what the I robot would build itself (another reach),
    # so holding the M robot's exact string is a real check.
    m = brains("robot_0", "M", reach=0.45)
    i = brains("robot_1", "I")
    bus = Bus([m, i])
    obs = placed({"robot_0": (12.0, 10.0), "robot_1": (10.0, 10.0)}, {"robot_1": [(3, RED, 10.0, 14.0)]})

    sent = bus.step(0, obs)
    (query,) = sent
    assert (query.asker, query.colour, query.query_id, query.step, query.seq) == ("robot_1", RED, 1, 0, 1)
    assert (query.x, query.y) == (10.0, 10.0)

    sent = bus.step(1, obs)
    (response,) = sent
    assert isinstance(response, KnowledgeResponse)
    assert (response.responder, response.asker, response.query_id, response.colour, response.step) == (
        "robot_0", "robot_1", query.query_id, RED, 1)
    assert response.subtree == m.strings[RED]
    assert RED not in i.known  # the answer is heard at the next step

    sent = bus.step(2, obs)
    assert sent == []  # the question is answered; nobody asks again
    assert i.known == {RED}
    assert i.strings[RED] == m.strings[RED] == response.subtree
    assert subtree_hash(i.strings[RED]) == subtree_hash(m.strings[RED]) == i.memory.held[RED].digest
    assert "reach=0.45" in i.strings[RED]
    assert i.strings[RED] != handler_string(RED)
    assert i.memory.held[RED].grafted_at == 2
    assert [(s.step, s.event, s.event_colour) for s in bus.states["robot_1"]] == [(0, "spawn", 255), (2, "graft", RED)]
    assert bus.states["robot_1"][-1].learned_mask == 1 << RED
    assert i.counts["queries_sent"] == 1
    assert i.counts["grafted"] == 1
    assert m.counts["responses_sent"] == 1
    # The grafted branch is live: the I robot now goes for the red target (to its left) ...
    assert bus.commands["robot_1"][2].angular == m.config.max_turn
    # ... and picks it up within the M robot's reach.
    command, _, _ = i.step(observe(3, targets=[(3, RED, 10.4, 10.0)]), [])
    assert (command.action, command.target_id) == (ACTION_PICK, 3)


def test_learned_knowledge_is_passed_on_unchanged(brains):
    m = brains("robot_0", "M", reach=0.45)
    near = brains("robot_1", "I")
    far = brains("robot_2", "I")
    bus = Bus([m, near, far])
    positions = {"robot_0": (2.0, 2.0), "robot_1": (6.0, 2.0), "robot_2": (10.0, 2.0)}  # far is 8 m from m
    sights = {"robot_1": [(1, YELLOW, 6.0, 5.0)]}
    for k in range(3):
        bus.step(k, placed(positions, sights))
    assert near.strings[YELLOW] == m.strings[YELLOW]
    sights = {"robot_2": [(1, YELLOW, 10.0, 5.0)]}
    for k in range(3, 6):
        bus.step(k, placed(positions, sights))
    assert far.strings[YELLOW] == near.strings[YELLOW] == m.strings[YELLOW]
    assert m.counts["responses_sent"] == 1
    assert near.counts["responses_sent"] == 1  # m was out of range of far


def test_several_askers_answered_in_one_step(brains):
    m = brains("robot_0", "M")
    askers = [brains(f"robot_{n}", "I") for n in (1, 2, 3)]
    bus = Bus([m, *askers])
    colours = {"robot_1": BLUE, "robot_2": GREEN, "robot_3": BLUE}
    positions = {"robot_0": (10.0, 10.0), "robot_1": (11.0, 10.0), "robot_2": (9.0, 10.0), "robot_3": (10.0, 12.0)}
    sights = {name: [(7, colour, 15.0, 15.0)] for name, colour in colours.items()}
    bus.step(0, placed(positions, sights))
    answers = bus.step(1, placed(positions, sights))
    assert [(r.asker, r.colour, r.seq) for r in answers] == [("robot_1", BLUE, 1), ("robot_2", GREEN, 2), ("robot_3", BLUE, 3)]
    bus.step(2, placed(positions, sights))
    for asker in askers:
        assert asker.strings == {colours[asker.name]: m.strings[colours[asker.name]]}


# ------------------------------------------------------------------ range


def test_an_m_robot_out_of_range_does_not_answer(brains):
    m = brains("robot_0", "M")
    i = brains("robot_1", "I", config(query_timeout=50))
    bus = Bus([m, i])
    obs = placed({"robot_0": (15.01, 10.0), "robot_1": (10.0, 10.0)}, {"robot_1": [(3, RED, 10.0, 14.0)]})
    for k in range(120):
        bus.step(k, obs)
    assert responses(bus.sent) == []
    assert m.counts["responses_sent"] == 0
    assert i.known == set()


def test_exactly_at_comm_range_is_in_range(brains):
    m = brains("robot_0", "M")
    i = brains("robot_1", "I")
    bus = Bus([m, i])
    obs = placed({"robot_0": (10.0 + m.config.comm_range, 10.0), "robot_1": (10.0, 10.0)}, {"robot_1": [(3, RED, 10.0, 14.0)]})
    for k in range(3):
        bus.step(k, obs)
    assert i.strings[RED] == m.strings[RED]


def test_an_answer_from_out_of_range_is_not_heard(brains):
    i = brains("robot_1", "I")
    _, (query,), _ = i.step(observe(0, targets=[(1, RED, 12.0, 10.0)]), [])
    far = response_to(query, handler_string(RED), responder="robot_0", x=10.0 + i.config.comm_range + 0.01)
    _, _, states = i.step(observe(1), [far])
    assert states == []
    assert i.known == set()
    assert i.counts["rejected"] == 0


# ------------------------------------------------------------------ query timing


def test_a_query_is_sent_only_when_an_unknown_colour_is_seen(brains):
    i = brains("robot_1", "I", config(query_timeout=10))
    _, outbox, _ = i.step(observe(0), [])
    assert outbox == []
    _, outbox, _ = i.step(observe(20, targets=[(3, GREEN, 12.0, 10.0)]), [])
    assert [(q.colour, q.step) for q in outbox] == [(GREEN, 20)]
    _, outbox, _ = i.step(observe(25), [])
    assert outbox == []


def test_a_late_answer_is_ignored(brains):
    i = brains("robot_1", "I", config(query_timeout=50))
    _, (query,), _ = i.step(observe(0, targets=[(3, RED, 12.0, 10.0)]), [])
    _, _, states = i.step(observe(50), [response_to(query, handler_string(RED), step=49)])
    assert states == []
    assert i.known == set()
    assert i.counts["rejected"] == 0
    assert i.counts["grafted"] == 0


def test_one_graft_per_query(brains):
    i = brains("robot_1", "I")
    _, (query,), _ = i.step(observe(0, targets=[(3, RED, 12.0, 10.0)]), [])
    _, _, states = i.step(observe(1), [response_to(query, handler_string(RED), responder="robot_5")])
    assert [s.event for s in states] == ["graft"]
    # A second, different answer to the same query in a later step changes nothing.
    _, _, states = i.step(observe(2), [response_to(query, handler_string(RED, reach=0.5), responder="robot_6")])
    assert states == []
    assert i.strings[RED] == handler_string(RED)


# ------------------------------------------------------------------ canonical order


def test_first_response_in_canonical_order_wins(brains):
    # robot_10 and robot_9 both answer; robot_9 comes first (by robot index, not by text).
    m10 = brains("robot_10", "M", reach=0.32)
    m9 = brains("robot_9", "M", reach=0.31)
    i = brains("robot_1", "I")
    bus = Bus([m10, m9, i])
    positions = {"robot_10": (11.0, 10.0), "robot_9": (9.0, 10.0), "robot_1": (10.0, 10.0)}
    obs = placed(positions, {"robot_1": [(3, GREEN, 10.0, 14.0)]})
    bus.step(0, obs)
    answers = bus.step(1, obs)
    assert [r.responder for r in answers] == ["robot_10", "robot_9"]  # as the bus happens to deliver them
    assert m10.strings[GREEN] != m9.strings[GREEN]
    bus.step(2, obs)
    assert i.strings[GREEN] == m9.strings[GREEN]
    assert i.counts["grafted"] == 1
    assert i.counts["rejected"] == 0
    assert i.counts["duplicates"] == 0
    assert [s.event for s in bus.states["robot_1"]] == ["spawn", "graft"]


@pytest.mark.parametrize("order", [(0, 1), (1, 0)])
def test_inbox_order_does_not_matter(brains, order):
    i = brains("robot_1", "I")
    _, (query,), _ = i.step(observe(0, targets=[(3, GREEN, 12.0, 10.0)]), [])
    inbox = [
        response_to(query, handler_string(GREEN, reach=0.2), responder="robot_3", seq=7),
        response_to(query, handler_string(GREEN, reach=0.9), responder="robot_12", seq=1),
    ]
    i.step(observe(1), [inbox[n] for n in order])
    assert i.strings[GREEN] == handler_string(GREEN, reach=0.2)


def test_canonical_order_is_by_robot_index_then_sequence():
    def q(asker, seq):
        return KnowledgeQuery(0, seq, 1, asker, 0.0, 0.0, RED)

    messages = [q("robot_10", 1), q("robot_9", 2), q("robot_9", 1), q("robot_100", 1), q("robot_0", 5)]
    ordered = [(m.asker, m.seq) for m in canonical_order(messages)]
    assert ordered == [("robot_0", 5), ("robot_9", 1), ("robot_9", 2), ("robot_10", 1), ("robot_100", 1)]
    assert robot_sort_key("robot_10") > robot_sort_key("robot_9")


# ------------------------------------------------------------------ unsolicited and foreign messages


def test_an_unsolicited_response_is_rejected_and_counted(brains):
    i = brains("robot_1", "I")
    bogus = KnowledgeResponse(0, 1, 99, "robot_0", "robot_1", 10.0, 10.0, RED, handler_string(RED))
    tree = i.tree_text()
    _, _, states = i.step(observe(1), [bogus])
    assert [(s.event, s.event_colour, s.reason) for s in states] == [
        ("spawn", 255, ""), ("reject", RED, "unsolicited: no open query with this id and colour")]
    assert i.counts["rejected"] == 1
    assert i.known == set()
    assert i.tree_text() == tree


def test_a_response_with_the_wrong_colour_for_its_query_is_unsolicited(brains):
    i = brains("robot_1", "I")
    _, (query,), _ = i.step(observe(0, targets=[(3, RED, 12.0, 10.0)]), [])
    wrong = KnowledgeResponse(1, 1, query.query_id, "robot_0", "robot_1", 10.0, 10.0, BLUE, handler_string(BLUE))
    odd = KnowledgeResponse(1, 2, query.query_id, "robot_0", "robot_1", 10.0, 10.0, 7, handler_string(RED))
    _, _, states = i.step(observe(1), [wrong, odd])
    assert [(s.event, s.event_colour) for s in states] == [("reject", BLUE), ("reject", 255)]
    assert i.counts["rejected"] == 2
    assert i.known == set()
    # The real query is still open.
    _, _, states = i.step(observe(2), [response_to(query, handler_string(RED))])
    assert [s.event for s in states] == ["graft"]


def test_responses_for_other_robots_are_ignored(brains):
    i = brains("robot_1", "I")
    other = KnowledgeResponse(0, 1, 1, "robot_0", "robot_2", 10.0, 10.0, RED, handler_string(RED))
    _, _, states = i.step(observe(1), [other])
    assert [s.event for s in states] == ["spawn"]
    assert i.counts["rejected"] == 0
    assert i.known == set()


def test_a_robot_ignores_its_own_messages(brains):
    m = brains("robot_0", "M")
    own = KnowledgeQuery(0, 1, 1, "robot_0", 10.0, 10.0, RED)
    _, outbox, _ = m.step(observe(1), [own])
    assert outbox == []


def test_only_robots_that_know_answer(brains):
    r = brains("robot_0", "R")
    i = brains("robot_2", "I")
    asks = [KnowledgeQuery(0, n + 1, n + 1, "robot_1", 10.0, 10.0, c) for n, c in enumerate((RED, GREEN))]
    _, out_r, _ = r.step(observe(1), asks)
    _, out_i, _ = i.step(observe(1), asks)
    assert [(m.colour, m.subtree) for m in out_r] == [(RED, r.strings[RED])]
    assert out_i == []


def test_without_sharing_nobody_asks_or_answers(brains):
    m = brains("robot_0", "M", config(sharing=False))
    i = brains("robot_1", "I", config(sharing=False))
    bus = Bus([m, i])
    obs = placed({"robot_0": (11.0, 10.0), "robot_1": (10.0, 10.0)}, {"robot_1": [(3, RED, 10.0, 14.0)]})
    for k in range(5):
        bus.step(k, obs)
    assert bus.sent == []
    assert i.known == set()
    _, outbox, _ = m.step(observe(5), [KnowledgeQuery(4, 1, 1, "robot_1", 10.0, 10.0, RED)])
    assert outbox == []


def test_every_response_string_parses_to_its_colour(brains):
    m = brains("robot_0", "M")
    for colour, text in m.strings.items():
        assert handled_colour(parse(text)) == colour
