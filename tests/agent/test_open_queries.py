"""KT-BT's exchange rules (issue 13), one test per rule, through Brain.step only.

- a query is open for its lifetime; a knower that comes within range while it
  is open answers it, once;
- the asker grafts the first valid answer and closes the query; later answers
  are counted and dropped;
- a robot asks about an unknown colour whatever else it sees or does; not
  again while the query is open, and after it expired only at a new sighting;
- memory size counts innate colours; unlimited memory.
"""

from __future__ import annotations

import pytest

from agent_helpers import CONFIG, Bus, config, handler_string, observe, response_to, teach
from ephem_core.config.brain import BrainConfig
from ephem_core.errors import ConfigError
from ephem_core.messages import ACTION_PICK, BLUE, GREEN, RED, YELLOW, KnowledgeQuery, KnowledgeResponse
from ephem_analysis.metrics import MetricsAccumulator


def queries(messages, colour=None):
    return [m for m in messages if isinstance(m, KnowledgeQuery) and (colour is None or m.colour == colour)]


def responses(messages):
    return [m for m in messages if isinstance(m, KnowledgeResponse)]


def events(states):
    return [(s.event, s.event_colour) for s in states if s.event != "spawn"]


# ------------------------------------------------------------------ the open window


def test_a_knower_that_comes_within_range_while_the_query_is_open_answers_it(brains):
    cfg = config(comm_range=1.0, query_timeout=500, query_repeat_period=20)
    m, i = brains("robot_0", "M", cfg), brains("robot_1", "I", cfg)
    bus = Bus([m, i])
    arrive = 230  # the M robot drives in from far away and is within 1 m from this step on

    def observations(brain, k):
        if brain is i:
            return observe(k, 10.0, 10.0, targets=[(3, RED, 12.0, 10.0)] if k == 0 else [])
        return observe(k, 10.5 if k >= arrive else 15.0, 10.0)

    for k in range(arrive + 30):
        bus.step(k, observations)
    answers = responses(bus.sent)
    # The first repeat it can hear is the one of step 240: it answers in the next step.
    assert [(r.responder, r.step) for r in answers] == [("robot_0", 241)]
    assert i.known == {RED}
    assert i.memory.held[RED].grafted_at == 242
    first = queries(bus.sent)
    assert {q.query_id for q in first} == {1}
    assert [q.step for q in first] == list(range(0, 241, 20))
    assert i.counts["queries_sent"] == 1
    assert i.repeats_sent == 12
    assert not i.queries  # answered: closed, no more repeats


def test_a_query_closes_unanswered_after_its_lifetime(brains):
    cfg = config(comm_range=1.0, query_timeout=100, query_repeat_period=20)
    m, i = brains("robot_0", "M", cfg), brains("robot_1", "I", cfg)
    bus = Bus([m, i])

    def observations(brain, k):
        if brain is i:
            return observe(k, 10.0, 10.0, targets=[(3, RED, 12.0, 10.0)] if k == 0 else [])
        return observe(k, 10.5 if k >= 100 else 15.0, 10.0)  # in range only once the query closed

    for k in range(300):
        bus.step(k, observations)
    assert [q.step for q in queries(bus.sent)] == [0, 20, 40, 60, 80]
    assert responses(bus.sent) == []
    assert i.known == set()
    assert not i.queries


def test_the_open_window_lifetime_is_500(brains):
    assert CONFIG.query_timeout == 500
    i = brains("robot_1", "I")
    sent = [k for k in range(1200) if i.step(observe(k, targets=[(3, RED, 12.0, 10.0)] if k == 0 else []), [])[1]]
    assert sent[0] == 0
    assert sent[-1] < 500
    assert len(sent) == 1 + (499 // CONFIG.query_repeat_period)


def test_each_robot_answers_a_query_once_however_often_it_is_announced(brains):
    m = brains("robot_0", "M")
    query = KnowledgeQuery(0, 1, 7, "robot_1", 10.0, 10.0, RED)
    answers = []
    for k in range(1, 200):
        announced = KnowledgeQuery(k - 1, 1, 7, "robot_1", 10.0, 10.0, RED) if k % 20 == 1 else None
        _, outbox, _ = m.step(observe(k, 10.2, 10.0), [announced] if announced else [])
        answers += responses(outbox)
    assert [(r.query_id, r.step) for r in answers] == [(query.query_id, 1)]
    # Another query of the same asker is another question.
    _, outbox, _ = m.step(observe(200, 10.2, 10.0), [KnowledgeQuery(199, 1, 8, "robot_1", 10.0, 10.0, RED)])
    assert [r.query_id for r in responses(outbox)] == [8]


# ------------------------------------------------------------------ one accepted answer


def test_the_first_valid_answer_is_grafted_and_later_ones_are_counted_and_dropped(brains):
    i = brains("robot_1", "I", config(query_timeout=100))
    _, (query,), _ = i.step(observe(0, targets=[(3, RED, 12.0, 10.0)]), [])
    two = [response_to(query, handler_string(RED), responder="robot_2"),
           response_to(query, handler_string(RED), responder="robot_3")]
    _, _, states = i.step(observe(1), two)
    assert events(states) == [("graft", RED)]
    # A third knower answers a step later: the query is closed.
    _, _, states = i.step(observe(2), [response_to(query, handler_string(RED), responder="robot_4", step=1)])
    assert states == []
    assert i.counts["grafted"] == 1
    assert i.late_answers == 2
    assert i.counts["rejected"] == 0
    assert i.counts["duplicates"] == 0


def test_a_bad_answer_leaves_the_query_open(brains):
    i = brains("robot_1", "I", config(query_timeout=100))
    _, (query,), _ = i.step(observe(0, targets=[(3, RED, 12.0, 10.0)]), [])
    _, _, states = i.step(observe(1), [response_to(query, "not a subtree", responder="robot_2")])
    assert events(states) == [("reject", RED)]
    assert RED in i.queries
    _, _, states = i.step(observe(30), [response_to(query, handler_string(RED), responder="robot_3", step=29)])
    assert events(states) == [("graft", RED)]
    assert not i.queries


def test_one_graft_per_answered_query_in_a_swarm(brains):
    cfg = config(comm_range=3.0, query_timeout=200, query_repeat_period=10)
    team = [brains(f"robot_{k}", "M" if k < 3 else "I", cfg) for k in range(6)]
    bus = Bus(team)
    places = {b.name: (8.0 + k, 10.0) for k, b in enumerate(team)}

    def observations(brain, k):
        x, y = places[brain.name]
        seen = [(k, k % 4, x + 0.5, y)] if k % 37 == 0 else []
        return observe(k, x, y, targets=seen)

    for k in range(400):
        bus.step(k, observations)
    askers = team[3:]
    grafted = sum(b.counts["grafted"] for b in askers)
    answered = {(r.asker, r.query_id) for r in responses(bus.sent)}
    assert grafted == len(answered) > 0  # exactly one learning event per answered query
    assert sum(b.late_answers for b in askers) == len(responses(bus.sent)) - grafted


# ------------------------------------------------------------------ when a robot asks


def test_a_robot_asks_about_an_unknown_colour_beside_a_known_target(brains):
    r = brains("robot_1", "R")
    # A red target at reach and a green one beside it: it picks the red one and asks about green.
    command, outbox, _ = r.step(observe(0, targets=[(1, RED, 10.1, 10.0), (2, GREEN, 10.5, 10.0)]), [])
    assert command.action == ACTION_PICK
    assert command.target_id == 1
    assert [q.colour for q in queries(outbox)] == [GREEN]


def test_a_robot_asks_while_carrying_and_while_avoiding(brains):
    r = brains("robot_1", "R")
    _, outbox, _ = r.step(observe(0, carrying=5, carrying_colour=RED, targets=[(2, BLUE, 11.0, 10.0)]), [])
    assert [q.colour for q in queries(outbox)] == [BLUE]
    i = brains("robot_2", "I")
    _, outbox, _ = i.step(observe(0, theta=0.0, robots=[(10.2, 10.0)], targets=[(2, YELLOW, 11.0, 10.0)]), [])
    assert [q.colour for q in queries(outbox)] == [YELLOW]


def test_no_re_ask_while_open_and_after_expiry_only_at_a_new_sighting(brains):
    i = brains("robot_1", "I", config(query_timeout=50, query_repeat_period=20))
    both = [(3, RED, 10.0, 14.0), (4, BLUE, 13.0, 14.0)]
    sent = []
    for k in range(200):
        targets = [] if k == 150 else both  # out of sight for one step at 150, then met again
        _, outbox, _ = i.step(observe(k, targets=targets), [])
        sent += [(k, m.colour, m.query_id) for m in outbox]
    assert sent == [
        (0, RED, 1), (0, BLUE, 2), (20, RED, 1), (20, BLUE, 2), (40, RED, 1), (40, BLUE, 2),
        (151, RED, 3), (151, BLUE, 4), (171, RED, 3), (171, BLUE, 4), (191, RED, 3), (191, BLUE, 4),
    ]
    assert i.counts["queries_sent"] == 4


def test_forgotten_then_met_again_asks_again(brains):
    i = brains("robot_1", "I", config(memory_duration=100, check_period=10))
    red = [(3, RED, 12.0, 10.0)]
    _, (query,), _ = i.step(observe(0, targets=red), [])
    i.step(observe(1, targets=red), [response_to(query, handler_string(RED))])
    assert i.known == {RED}
    assert not i.sighted
    for k in range(2, 120):
        _, outbox, _ = i.step(observe(k), [])
        assert outbox == []
    assert i.known == set()  # forgotten at the first check past 100 iterations
    _, outbox, _ = i.step(observe(120, targets=red), [])
    assert [(q.colour, q.query_id) for q in queries(outbox)] == [(RED, 2)]


# ------------------------------------------------------------------ memory size with innate colours


def test_memory_size_counts_innate_colours(brains):
    r = brains("robot_1", "R", config(memory_size=2))
    assert r.capacity == 1
    teach(r, GREEN, 0)
    assert r.known == {RED, GREEN}
    # Full (2 colours known): it sees blue and does not ask (the reference never replaces one).
    _, outbox, _ = r.step(observe(10, targets=[(5, BLUE, 11.0, 10.0)]), [])
    assert outbox == []
    assert r.known == {RED, GREEN}


@pytest.mark.parametrize(("kind", "size", "capacity"), [("I", 2, 2), ("R", 1, 0), ("M", 4, 0), ("M", 2, 0), ("G", 4, 3)])
def test_learned_slots_are_size_minus_innate(brains, kind, size, capacity):
    brain = brains("robot_1", kind, config(memory_size=size))
    assert brain.capacity == capacity
    unknown = [c for c in (RED, GREEN, YELLOW, BLUE) if c not in brain.innate]
    learned = 0
    for n, colour in enumerate(unknown):
        _, outbox, _ = brain.step(observe(10 * n, targets=[(n, colour, 12.0, 10.0)]), [])
        if queries(outbox):
            brain.step(observe(10 * n + 1), [response_to(queries(outbox)[0], handler_string(colour))])
            learned += 1
    assert learned == len(brain.memory.held) == capacity
    assert brain.known >= brain.innate  # innate never given up for room


def test_ask_when_full_evicts_but_never_innate(brains):
    r = brains("robot_1", "R", config(memory_size=2, ask_when_full=True))
    teach(r, GREEN, 0)
    states = teach(r, BLUE, 10)
    assert events(states) == [("evict", GREEN), ("graft", BLUE)]
    assert r.known == {RED, BLUE}


# ------------------------------------------------------------------ unlimited memory


def test_unlimited_memory_keeps_everything_learned(brains):
    i = brains("robot_1", "I", config(memory_duration=None, memory_size=None, check_period=100))
    for n, colour in enumerate((RED, GREEN, YELLOW, BLUE)):
        teach(i, colour, 10 * n)
    for k in range(100, 1_000_001, 10_000):
        _, _, states = i.step(observe(k), [])
        assert states == []
    assert i.known == {RED, GREEN, YELLOW, BLUE}
    assert i.counts["forgotten"] == 0


def test_unlimited_memory_from_yaml_null():
    from ephem_core.config.params import build

    cfg = build(BrainConfig, {"memory_duration": None, "memory_size": None}, "brain")
    assert cfg.memory_duration is None
    assert cfg.memory_size is None
    for key, value, message in (("memory_size", 0, "must be >= 1"), ("memory_duration", -1, "must be >= 1"),
                                ("memory_size", 1.5, "must be an integer or null"),
                                ("memory_size", True, "must be an integer or null")):
        with pytest.raises(ConfigError, match=f"brain.{key}: {message}"):
            build(BrainConfig, {key: value}, "brain")


# ------------------------------------------------------------------ counting


def test_a_repeated_announcement_counts_as_one_query():
    metrics = MetricsAccumulator(["I", "M"], 300)
    for k in (0, 20, 40, 60):
        metrics.knowledge_message(KnowledgeQuery(k, 1, 1, "robot_0", 1.0, 1.0, RED))
    metrics.knowledge_message(KnowledgeQuery(61, 1, 2, "robot_0", 1.0, 1.0, GREEN))
    metrics.knowledge_message(KnowledgeResponse(62, 1, 2, "robot_1", "robot_0", 1.0, 1.0, GREEN, "x"))
    row = metrics.finish()[1]
    assert row["queries_sent"] == 2
    assert row["responses_sent"] == 1


def test_open_queries_hold_their_slot(brains):
    i = brains("robot_1", "I", config(memory_size=2))
    # Three unknown colours in view, two learned slots: it asks about the two nearest.
    seen = [(1, BLUE, 10.5, 10.0), (2, RED, 11.0, 10.0), (3, GREEN, 12.0, 10.0)]
    _, outbox, _ = i.step(observe(0, targets=seen), [])
    assert [q.colour for q in queries(outbox)] == [BLUE, RED]
    # Blue answered: one learned, one open: still no room for green.
    blue = queries(outbox)[0]
    _, outbox, _ = i.step(observe(1, targets=seen), [response_to(blue, handler_string(BLUE))])
    assert queries(outbox) == []
    assert i.known == {BLUE}
