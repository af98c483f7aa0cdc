"""The ephemeral memory manager, through Brain.step and through EphemeralMemory directly."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from agent_helpers import config, handler_string, observe, response_to, teach
from ephem_agent.codec import serialize
from ephem_core.config.brain import EVICTION_POLICIES
from ephem_agent.memory import EphemeralMemory
from ephem_core.messages import ACTION_DROP, BLUE, COLOURS, GREEN, RED, YELLOW
from ephem_agent.subtree import composite, leaf, subtree_hash


def events(states, *names):
    return [(s.event, s.event_colour) for s in states if not names or s.event in names]


def held(brain) -> set[int]:
    return set(brain.memory.held)


def assert_consistent(brain):
    """Tree, strings, known set, memory and the knowledge state all agree."""
    known = brain.innate | held(brain)
    assert brain.known == known
    assert set(brain.strings) == known
    assert sorted(brain.handlers) == sorted(known)
    assert len(brain.knowledge.children) == len(known)
    state = brain.state(0, "check")
    assert state.known_mask == sum(1 << c for c in known)
    assert state.learned_at == [brain.memory.held[c].grafted_at if c in brain.memory.held else -1 for c in COLOURS]
    counts = brain.counts
    assert counts["grafted"] - counts["forgotten"] - counts["evicted"] == len(brain.memory.held)


# ------------------------------------------------------------------ duration


def test_gone_after_the_duration_and_not_before_every_step(brains):
    brain = brains("robot_1", "I", config(memory_duration=1000, check_period=1))
    states = teach(brain, RED, 10)
    assert events(states) == [("graft", RED)]
    grafted_at = 11
    assert brain.memory.held[RED].grafted_at == grafted_at
    for k in range(grafted_at + 1, grafted_at + 1000 + 1):  # age 1 .. 1000: kept
        _, _, states = brain.step(observe(k), [])
        assert states == [], k
        assert RED in brain.known, k
    _, _, states = brain.step(observe(grafted_at + 1001), [])  # age 1001 > duration
    assert events(states) == [("forget", RED)]
    assert states[0].learned_mask == 0
    assert states[0].forgotten == 1
    assert states[0].learned_at[RED] == -1
    assert brain.known == set()
    assert brain.strings == {}
    assert brain.knowledge.children == []
    assert_consistent(brain)


@pytest.mark.parametrize("duration", [1000, 2000, 5000, 10000, 20000])
def test_gone_at_the_first_check_past_the_duration(brains, duration):
    period = 100
    brain = brains("robot_1", "I", config(memory_duration=duration, check_period=period))
    teach(brain, GREEN, 40)
    grafted_at = 41
    first_check = (grafted_at + duration) // period * period + period  # first multiple of 100 with age > duration
    # Step only where something could happen: every check, and the steps around the expiry.
    steps = sorted(set(range(period, first_check, period)) | {grafted_at + duration, first_check - 1})
    for k in steps:
        _, _, states = brain.step(observe(k), [])
        assert states == [], k
        assert GREEN in brain.known, k
    _, _, states = brain.step(observe(first_check), [])
    assert events(states) == [("forget", GREEN)]
    assert first_check - grafted_at > duration >= first_check - period - grafted_at
    assert_consistent(brain)


def test_relearned_after_forgetting(brains):
    brain = brains("robot_1", "I", config(memory_duration=1000, check_period=100, query_timeout=500))
    teach(brain, RED, 0)
    brain.step(observe(1100), [])
    assert RED not in brain.known
    states = teach(brain, RED, 1200)
    assert events(states) == [("graft", RED)]
    assert brain.memory.held[RED].grafted_at == 1201
    assert brain.counts["grafted"] == 2
    assert_consistent(brain)


def test_memory_due_directly():
    memory = EphemeralMemory(duration=50, size=4, policy="oldest", check_period=10)
    memory.add(RED, "r", 5)
    memory.add(GREEN, "g", 12)
    assert memory.due(50, set()) == []  # RED is 45 old
    assert memory.due(55, set()) == []  # 50 old, and not a check step anyway
    assert memory.due(60, set()) == [(RED, "forget")]  # 55 > 50 at a check step
    memory.remove(RED)
    assert memory.due(62, set()) == []  # GREEN is 50 old, not more
    assert memory.due(70, {GREEN}) == []  # due, but in use: deferred
    assert memory.due(71, {GREEN}) == []
    assert memory.due(73, set()) == [(GREEN, "forget")]  # released at any step once free


# ------------------------------------------------------------------ innate


@pytest.mark.parametrize("kind", ["M", "R", "B"])
def test_innate_knowledge_stays_forever(brains, kind):
    brain = brains("robot_2", kind, config(memory_duration=1000, check_period=100, memory_size=1))
    before = dict(brain.strings)
    tree_before = brain.tree_text()
    for k in range(0, 60_001, 100):
        _, _, states = brain.step(observe(k), [])
        assert all(s.event == "spawn" for s in states)
    assert brain.strings == before
    assert brain.tree_text() == tree_before
    assert brain.memory.held == {}
    assert brain.counts["forgotten"] == 0
    assert brain.state(60_000, "check").innate_mask == sum(1 << c for c in brain.innate)


def test_learned_forgotten_innate_kept(brains):
    brain = brains("robot_2", "R", config(memory_duration=1000, check_period=100))
    teach(brain, YELLOW, 50)
    assert brain.known == {RED, YELLOW}
    _, _, states = brain.step(observe(1100), [])
    assert events(states) == [("forget", YELLOW)]
    assert brain.known == {RED}
    assert brain.strings[RED] == handler_string(RED)
    assert [c.name for c in brain.knowledge.children] == ["handle_R"]
    assert_consistent(brain)


def test_innate_colours_are_never_learned_again(brains):
    brain = brains("robot_2", "M", config(memory_size=1))
    assert brain.memory.held == {}
    decision = brain.memory.decide_graft(RED, subtree_hash(handler_string(RED)), brain.innate, set())
    assert not decision.accept
    assert decision.reason == "duplicate: R is innate"


# ------------------------------------------------------------------ size and eviction


def test_oldest_evicts_the_earliest_graft(brains):
    brain = brains("robot_1", "I", config(memory_size=2, eviction="oldest", ask_when_full=True))
    teach(brain, BLUE, 10)
    teach(brain, RED, 20)
    brain.step(observe(25, targets=[(1, BLUE, 11.0, 10.0)]), [])  # using BLUE does not save it
    states = teach(brain, GREEN, 30)
    assert events(states) == [("evict", BLUE), ("graft", GREEN)]
    assert held(brain) == {RED, GREEN}
    assert brain.counts["evicted"] == 1
    assert states[0].learned_mask == 1 << RED  # the evict state is published before the graft
    assert_consistent(brain)


def test_lru_evicts_the_least_recently_used(brains):
    brain = brains("robot_1", "I", config(memory_size=2, eviction="lru", ask_when_full=True))
    teach(brain, BLUE, 10)
    teach(brain, RED, 20)
    brain.step(observe(25, targets=[(1, BLUE, 11.0, 10.0)]), [])  # BLUE's condition held at 25
    assert brain.memory.held[BLUE].last_used == 25
    assert brain.memory.held[RED].last_used == 21
    states = teach(brain, GREEN, 30)
    assert events(states) == [("evict", RED), ("graft", GREEN)]
    assert held(brain) == {BLUE, GREEN}
    assert_consistent(brain)


def test_reject_keeps_what_is_held(brains):
    brain = brains("robot_1", "I", config(memory_size=2, eviction="reject", ask_when_full=True))
    teach(brain, BLUE, 10)
    teach(brain, RED, 20)
    tree = brain.tree_text()
    states = teach(brain, GREEN, 30)
    assert [(s.event, s.event_colour, s.reason) for s in states] == [("reject", GREEN, "memory full (2), policy reject")]
    assert held(brain) == {BLUE, RED}
    assert brain.tree_text() == tree
    assert brain.counts["rejected"] == 1
    assert brain.counts["evicted"] == 0
    assert_consistent(brain)


@pytest.mark.parametrize("policy", ["oldest", "lru"])
def test_a_subtree_in_use_is_never_evicted(brains, policy):
    brain = brains("robot_1", "I", config(memory_size=1, eviction=policy, ask_when_full=True))
    teach(brain, RED, 10)
    _, outbox, _ = brain.step(observe(20, targets=[(1, GREEN, 11.0, 10.0)]), [])
    (query,) = outbox
    # The answer arrives while the robot carries a red target (it picked one up meanwhile).
    carrying = observe(21, carrying=5, carrying_colour=RED)
    _, _, states = brain.step(carrying, [response_to(query, handler_string(GREEN))])
    assert [(s.event, s.reason) for s in states] == [("reject", "memory full (1), all in use")]
    assert held(brain) == {RED}
    assert_consistent(brain)


def test_size_one_alternates(brains):
    brain = brains("robot_1", "I", config(memory_size=1, query_timeout=5, ask_when_full=True))
    colours = [RED, GREEN, RED, BLUE, YELLOW, RED]
    for i, colour in enumerate(colours):
        states = teach(brain, colour, 100 * i)
        expected = [("graft", colour)] if i == 0 else [("evict", colours[i - 1]), ("graft", colour)]
        assert events(states) == expected
        assert held(brain) == {colour}
    assert brain.counts["grafted"] == 6
    assert brain.counts["evicted"] == 5
    assert_consistent(brain)


# Model-based: any sequence of grafts and uses, under every policy and size.
OPS = st.lists(
    st.tuples(
        st.sampled_from(["teach", "teach", "see"]),
        st.sampled_from(COLOURS),
        st.integers(2, 30),  # steps since the previous operation
    ),
    min_size=2,
    max_size=20,
)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(policy=st.sampled_from(EVICTION_POLICIES), size=st.sampled_from([1, 1, 2, 2, 3, 4]), kind=st.sampled_from("IIIRG"), ops=OPS)
def test_size_limit_holds_for_any_graft_sequence(brains, policy, size, kind, ops):
    brain = brains(f"robot_{size}", kind, config(memory_size=size, eviction=policy, query_timeout=2, ask_when_full=True))
    memory_size, size = size, size - len(brain.innate)  # memory_size counts innate colours too
    model: dict[int, list[int]] = {}  # colour -> [grafted_at, last_used]
    step = 0
    for op, colour, gap in ops:
        step += gap
        if size <= 0 and colour not in brain.known:
            _, outbox, _ = brain.step(observe(step, targets=[(1, colour, 11.0, 10.0)]), [])
            assert outbox == []  # no room for anything learned: it never asks
            continue
        if op == "see" and colour not in brain.known:
            brain.step(observe(step), [])  # seeing it would make it ask: see nothing instead
            continue
        if op == "see" or colour in brain.known:
            _, outbox, _ = brain.step(observe(step, targets=[(1, colour, 11.0, 10.0)]), [])
            if colour in brain.known:
                assert outbox == []  # never asks for what it knows
                if colour in model:
                    model[colour][1] = step
            continue
        states = teach(brain, colour, step)
        step += 1
        if len(model) < size:
            expected_victim, accepted = None, True
        elif policy == "reject":
            expected_victim, accepted = None, False
        else:
            key = (lambda c: (model[c][0], c)) if policy == "oldest" else (lambda c: (model[c][1], model[c][0], c))
            expected_victim, accepted = min(model, key=key), True
        got = events(states)
        if not accepted:
            assert got == [("reject", colour)]
        elif expected_victim is None:
            assert got == [("graft", colour)]
        else:
            assert got == [("evict", expected_victim), ("graft", colour)]
            del model[expected_victim]
        if accepted:
            model[colour] = [step, step]
        assert set(model) == held(brain)
        assert len(brain.known) <= memory_size
        assert_consistent(brain)
    event(f"{policy}: evicted {min(brain.counts['evicted'], 3)}+, rejected {min(brain.counts['rejected'], 1)}+")


@settings(max_examples=200, deadline=None)
@given(
    policy=st.sampled_from(EVICTION_POLICIES),
    size=st.integers(1, 4),
    ops=st.lists(st.tuples(st.sampled_from(COLOURS), st.integers(0, 2), st.integers(0, 20),
                           st.frozensets(st.sampled_from(COLOURS)), st.frozensets(st.sampled_from(COLOURS))),
                 max_size=30),
)
def test_memory_decisions_for_any_sequence(policy, size, ops):
    """EphemeralMemory alone: the size bound, the policy's victim, in-use protection, duplicates."""
    memory = EphemeralMemory(duration=10**9, size=size, policy=policy, check_period=1)
    step = 0
    for colour, version, gap, in_use, touched in ops:
        step += gap
        for c in touched:
            memory.touch(c, step)
        snapshot = {c: (s.grafted_at, s.last_used, s.digest) for c, s in memory.held.items()}
        digest = f"{colour}:{version}"
        decision = memory.decide_graft(colour, digest, frozenset(), set(in_use))
        if colour in snapshot:
            assert not decision.accept
            assert decision.duplicate
            same = snapshot[colour][2] == digest
            assert decision.reason == f"duplicate: {'RGYB'[colour]} already held" + ("" if same else " (other version)")
        elif len(snapshot) < size:
            assert decision.accept
            assert decision.evict is None
        elif policy == "reject":
            assert not decision.accept
            assert decision.reason == f"memory full ({size}), policy reject"
        else:
            free = [c for c in snapshot if c not in in_use]
            if not free:
                assert not decision.accept
                assert decision.reason == f"memory full ({size}), all in use"
            else:
                assert decision.accept
                assert decision.evict in free
                if policy == "oldest":
                    assert snapshot[decision.evict][0] == min(snapshot[c][0] for c in free)
                else:
                    assert snapshot[decision.evict][1] == min(snapshot[c][1] for c in free)
        if decision.accept:
            if decision.evict is not None:
                memory.remove(decision.evict)
            memory.add(colour, digest, step)
        assert len(memory.held) <= size
        if policy == "reject":  # a graft never removes anything
            assert set(snapshot) <= set(memory.held)


# ------------------------------------------------------------------ deferred prune


def test_forget_waits_while_carrying_and_happens_right_after_the_drop(brains):
    brain = brains("robot_1", "I", config(memory_duration=100, check_period=100))
    teach(brain, RED, 0)  # grafted at 1, due at the check of step 200 (age 199 > 100)
    command, _, _ = brain.step(observe(2, targets=[(7, RED, 10.1, 10.0)]), [])
    assert command.target_id == 7  # pick
    for k in range(3, 300):  # carrying, on the way home, far past the expiry
        command, _, states = brain.step(observe(k, carrying=7, carrying_colour=RED), [])
        assert states == [], k
        assert RED in brain.known, k
        assert command.angular != 0.0 or command.linear != 0.0  # still delivering, not in limbo
    zx, zy = 1.0, 1.0  # the red zone's centre
    command, _, states = brain.step(observe(300, x=zx, y=zy, carrying=7, carrying_colour=RED), [])
    assert command.action == ACTION_DROP
    assert states == []
    _, _, states = brain.step(observe(301, x=zx, y=zy), [])  # not a check step: the deferred removal is released
    assert events(states) == [("forget", RED)]
    assert brain.known == set()
    assert_consistent(brain)


def test_forget_waits_while_the_branch_is_running(brains):
    brain = brains("robot_1", "I", config(memory_duration=100, check_period=1))
    teach(brain, BLUE, 0)
    for k in range(2, 200):  # approaching a blue target all the time: fetch is RUNNING
        _, _, states = brain.step(observe(k, targets=[(3, BLUE, 15.0, 10.0)]), [])
        assert states == [], k
        assert BLUE in brain.known, k
    _, _, states = brain.step(observe(200), [])  # the target is gone; the branch fails at this tick
    assert states == []
    assert BLUE in brain.known
    _, _, states = brain.step(observe(201), [])  # so the removal happens before the next tick
    assert events(states) == [("forget", BLUE)]
    assert_consistent(brain)


def test_not_carrying_another_colour_does_not_defer(brains):
    brain = brains("robot_1", "R", config(memory_duration=100, check_period=1))
    teach(brain, GREEN, 0)
    for k in range(2, 102):
        brain.step(observe(k, carrying=4, carrying_colour=RED), [])
    _, _, states = brain.step(observe(102, carrying=4, carrying_colour=RED), [])
    assert events(states) == [("forget", GREEN)]  # carrying red does not keep green


# ------------------------------------------------------------------ duplicates


def test_duplicate_answers_are_grafted_once(brains):
    brain = brains("robot_1", "I")
    _, outbox, _ = brain.step(observe(0, targets=[(1, RED, 12.0, 10.0)]), [])
    (query,) = outbox
    text = handler_string(RED)
    answers = [response_to(query, text, responder=f"robot_{i}", x=11.0, y=10.0) for i in (4, 7, 9)]
    _, _, states = brain.step(observe(1), answers)
    assert events(states) == [("graft", RED)]
    assert brain.counts["grafted"] == 1
    assert len(brain.knowledge.children) == 1
    # The same answers once more: still one.
    _, _, states = brain.step(observe(2), answers)
    assert events(states, "graft") == []
    assert len(brain.knowledge.children) == 1
    assert_consistent(brain)


def test_memory_refuses_the_same_hash_twice():
    memory = EphemeralMemory(duration=100, size=4)
    digest = subtree_hash(handler_string(RED))
    assert memory.decide_graft(RED, digest, frozenset(), set()).accept
    memory.add(RED, digest, 3)
    again = memory.decide_graft(RED, digest, frozenset(), set())
    assert (again.accept, again.duplicate, again.reason) == (False, True, "duplicate: R already held")
    other = memory.decide_graft(RED, subtree_hash(handler_string(RED, reach=0.5)), frozenset(), set())
    assert (other.accept, other.reason) == (False, "duplicate: R already held (other version)")
    assert memory.held[RED].grafted_at == 3


def test_equal_trees_share_one_hash():
    a = serialize(composite("seq", leaf("sense", colour=RED), leaf("deliver", colour=RED, radius=1.0, x=-0.0, y=2)))
    b = serialize(composite("seq", leaf("sense", colour=RED), leaf("deliver", colour=RED, radius=1, x=0.0, y=2.0)))
    assert a == b
    assert subtree_hash(a) == subtree_hash(b)


# ------------------------------------------------------------------ rejections

BAD = {
    "garbage": ("hello", "bad subtree: expected version header 'ephem/1', found 'hello' (at position 0)"),
    "truncated": (handler_string(RED)[:40], "bad subtree: "),
    "unknown": ("ephem/1 seq(sense(colour=R),os(colour=R))", "bad subtree: unknown behaviour 'os' (at position 28)"),
    "other-colour": (handler_string(GREEN), "bad subtree: subtree handles another colour than asked (at position 0)"),
    "not-knowledge": ("ephem/1 fetch(colour=R,reach=0.3)", "bad subtree: a knowledge subtree must be seq(sense(...), ...) (at position 0)"),
    "two-colours": ("ephem/1 seq(sense(colour=R),fetch(colour=G,reach=0.3))",
                    "bad subtree: a knowledge subtree must handle one colour, found 'GR' (at position 0)"),
    "huge": ("ephem/1 " + "x" * (1 << 20), "bad subtree: string longer than 4096 characters (1048584) (at position 4096)"),
    "surrogate": ("ephem/1 seq(\ud800)", "bad subtree: expected a behaviour or parameter name, found '\\ud800' (at position 12)"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_strings_are_rejected_counted_and_change_nothing(brains, name):
    text, reason = BAD[name]
    brain = brains("robot_1", "G")
    _, outbox, _ = brain.step(observe(0, targets=[(1, RED, 12.0, 10.0)]), [])
    (query,) = outbox
    tree, strings, memory = brain.tree_text(), dict(brain.strings), dict(brain.memory.held)
    _, _, states = brain.step(observe(1), [response_to(query, text)])
    assert len(states) == 1
    assert states[0].event == "reject"
    assert states[0].event_colour == RED
    assert states[0].reason.startswith(reason)
    assert states[0].reason
    assert states[0].rejected == 1 == brain.counts["rejected"]
    assert brain.tree_text() == tree
    assert brain.strings == strings
    assert brain.memory.held == memory
    # Nothing changed: the query is still open, and a good answer is still taken.
    _, _, states = brain.step(observe(2), [response_to(query, handler_string(RED))])
    assert events(states) == [("graft", RED)]
    assert_consistent(brain)


def test_a_bad_answer_does_not_block_a_good_one_in_the_same_step(brains):
    brain = brains("robot_1", "I")
    _, (query,), _ = brain.step(observe(0, targets=[(1, RED, 12.0, 10.0)]), [])
    bad = response_to(query, "ephem/1 nope()", responder="robot_2")
    good = response_to(query, handler_string(RED), responder="robot_3")
    _, _, states = brain.step(observe(1), [good, bad])
    assert events(states) == [("reject", RED), ("graft", RED)]
    assert brain.strings[RED] == handler_string(RED)
