"""The reference simulator's exchange and memory rules (KTBT-MECHANISMS.md sections 2, 4, 6), one test each.

The pure parts (Pause, EntrySensor, first requester) are tested alone; the
rest through ``Brain.step`` with the reference defaults (``REFERENCE``: the
model's defaults but a 5 m radio, in the 20 m test arena).
"""

from __future__ import annotations

import dataclasses

from agent_helpers import REFERENCE, Bus, handler_string, observe, response_to
from ephem_agent.codec import parse
from ephem_agent.entry_sensing import EntrySensor
from ephem_agent.exchange import QUERY, TEACH, Pause
from ephem_core.messages import (
    ACTION_PICK,
    BLUE,
    GREEN,
    NO_COLOUR,
    NO_TARGET,
    RED,
    KnowledgeQuery,
    KnowledgeResponse,
)


def queries(messages):
    return [m for m in messages if isinstance(m, KnowledgeQuery)]


def responses(messages):
    return [m for m in messages if isinstance(m, KnowledgeResponse)]


def first_queries(messages):
    """Each query once (its first announcement)."""
    seen, out = set(), []
    for m in queries(messages):
        if (m.asker, m.query_id) not in seen:
            seen.add((m.asker, m.query_id))
            out.append(m)
    return out


# ------------------------------------------------------------------ the pause, pure


def test_a_pause_is_a_wait_then_a_cooldown_and_nothing_cuts_it_short():
    pause = Pause(wait=501, cooldown=500)
    pause.start(100, QUERY)
    assert [pause.waiting(s) for s in (100, 101, 601, 602)] == [True, True, True, False]
    assert [pause.cooling(s) for s in (601, 602, 1101, 1102)] == [False, True, True, False]
    assert pause.requesting(601)
    assert not pause.requesting(602)
    assert pause.sensing(601)
    assert not pause.sensing(602)
    assert pause.sensing(1102)
    assert pause.paused(1101)
    assert not pause.paused(1102)
    pause.start(200, TEACH)  # a new act starts a new pause (the reference's flags are set again)
    assert pause.waiting(701)
    assert not pause.requesting(300)


def test_no_pause_when_wait_and_cooldown_are_zero():
    pause = Pause(0, 0)
    pause.start(10, QUERY)
    assert not pause.waiting(11)
    assert not pause.cooling(11)
    assert not pause.paused(11)


# ------------------------------------------------------------------ edge-triggered sensing, pure


def test_a_target_is_seen_when_it_enters_range_only_while_sensing_is_on():
    sensor = EntrySensor()
    in_view = observe(0, targets=[(7, RED, 10.5, 10.0)])
    assert sensor.update(in_view, enabled=False) == (NO_TARGET, NO_COLOUR)  # entered while off: ignored
    in_view.step = 1
    assert sensor.update(in_view, enabled=True) == (NO_TARGET, NO_COLOUR)  # still in range: no new entry
    sensor.update(observe(2), enabled=True)  # it leaves
    assert sensor.update(observe(3, targets=[(7, RED, 10.5, 10.0)]), enabled=True) == (7, RED)  # and enters again
    # Latched, it stays latched while in range, even with sensing off (the cooldown keeps tsrObject).
    assert sensor.update(observe(4, targets=[(7, RED, 10.5, 10.0)]), enabled=False) == (7, RED)
    # Another target entering with sensing off clears the latch (the reference's dummy object).
    both = observe(5, targets=[(7, RED, 10.5, 10.0), (8, GREEN, 10.6, 10.0)])
    assert sensor.update(both, enabled=False) == (NO_TARGET, NO_COLOUR)


def test_of_targets_entering_together_the_nearest_is_latched():
    sensor = EntrySensor()
    assert sensor.update(observe(0, targets=[(3, BLUE, 10.2, 10.0), (1, RED, 10.5, 10.0)]), True) == (3, BLUE)


# ------------------------------------------------------------------ asking, waiting, cooling down


def test_a_query_stops_the_robot_for_the_wait_then_it_walks_blind_for_the_cooldown(brains):
    i = brains("robot_1", "I", REFERENCE)
    target = [(7, RED, 10.3, 10.0)]
    _, outbox, _ = i.step(observe(0, targets=target), [])
    assert [q.colour for q in queries(outbox)] == [RED]
    for k in range(1, 502):  # the wait: standing still, the open query announced every step (nobody answers)
        command, outbox, _ = i.step(observe(k, targets=target), [])
        assert command.linear == 0.0
        assert [q.query_id for q in queries(outbox)] == ([1] if k < 501 else [])  # open query_timeout = 501
    sent = []
    for k in range(502, 1002):  # the cooldown: no query, whatever enters range
        _, outbox, _ = i.step(observe(k, targets=[(8 + k % 2, RED, 10.3, 10.0)]), [])
        sent += queries(outbox)
    assert sent == []
    # After the cooldown a target entering range is a new sighting: a new query.
    i.step(observe(1002), [])
    _, outbox, _ = i.step(observe(1003, targets=[(20, RED, 10.3, 10.0)]), [])
    assert [(q.colour, q.query_id) for q in queries(outbox)] == [(RED, 2)]


def test_a_delivery_starts_the_wait_too(brains):
    m = brains("robot_0", "M", REFERENCE)
    zx, zy = m.ctx.arena.zone_centre(RED)
    command, _, _ = m.step(observe(0, zx, zy, carrying=5, carrying_colour=RED), [])
    assert command.action == 2  # ACTION_DROP at the zone
    for k in range(1, 502):
        command, _, _ = m.step(observe(k, zx, zy), [])
        assert command.linear == 0.0, k
    assert m.pause.waiting(501)
    assert m.pause.cooling(502)


def test_a_full_robot_still_asks_and_its_query_is_announced_once(brains):
    full = dataclasses.replace(REFERENCE, memory_size=1)
    r = brains("robot_2", "R", full)  # R knows red: with memory size 1 it is full
    sent = []
    for k in range(600):
        _, outbox, _ = r.step(observe(k, targets=[(4, GREEN, 10.3, 10.0)] if k < 5 else []), [])
        sent += queries(outbox)
    assert [(q.step, q.colour) for q in sent] == [(0, GREEN)]  # asked (counted), never repeated
    assert r.counts["queries_sent"] == 1


# ------------------------------------------------------------------ teachers


def requesters_and_teachers(brains, *kinds_and_places, config=REFERENCE):
    robots = [brains(f"robot_{k}", kind, config) for k, (kind, _) in enumerate(kinds_and_places)]
    places = {f"robot_{k}": place for k, (_, place) in enumerate(kinds_and_places)}
    return robots, places


def test_a_free_teacher_teaches_the_first_requester_in_range_and_pauses(brains):
    # robot_0 and robot_1 ask (red, green); robot_2 (M) hears both and teaches robot_0 only: lowest id.
    robots, places = requesters_and_teachers(brains, ("I", (10.0, 10.0)), ("I", (11.0, 10.0)), ("M", (12.0, 10.0)))
    sights = {"robot_0": [(1, RED, 10.3, 10.0)], "robot_1": [(2, GREEN, 11.3, 10.0)]}
    bus = Bus(robots)

    def obs(brain, k):
        x, y = places[brain.name]
        return observe(k, x, y, targets=sights.get(brain.name, []) if k == 0 else [])

    for k in range(600):
        bus.step(k, obs)
    answers = responses(bus.sent)
    assert [(a.responder, a.asker, a.step) for a in answers] == [("robot_2", "robot_0", 1)]
    assert robots[0].known == {RED}
    assert robots[1].known == set()
    assert robots[2].pause.reason == TEACH
    assert robots[2].pause.waiting(502)
    # robot_1's window passed while the teacher waited: it was never answered.
    assert robots[1].counts["grafted"] == 0
    assert len(first_queries(bus.sent)) == 2


def test_a_teacher_that_does_not_know_the_first_requesters_colour_teaches_nobody(brains):
    # robot_0 asks for green, robot_1 for blue; the teacher (R robot) knows neither... nor does
    # it pass over robot_0 to serve robot_1 with a colour it would know (here: it knows red only).
    robots, places = requesters_and_teachers(brains, ("I", (10.0, 10.0)), ("I", (11.0, 10.0)), ("R", (12.0, 10.0)))
    sights = {"robot_0": [(1, GREEN, 10.3, 10.0)], "robot_1": [(2, RED, 11.3, 10.0)]}
    bus = Bus(robots)

    def obs(brain, k):
        x, y = places[brain.name]
        return observe(k, x, y, targets=sights.get(brain.name, []) if k == 0 else [])

    for k in range(100):
        bus.step(k, obs)
    assert responses(bus.sent) == []  # robot_0 is first in range; the R robot cannot teach it green


def test_a_busy_robot_does_not_teach(brains):
    robots, places = requesters_and_teachers(brains, ("I", (10.0, 10.0)), ("M", (12.0, 10.0)))
    bus = Bus(robots)

    def obs(brain, k):
        x, y = places[brain.name]
        if brain.name == "robot_1":  # the M robot carries a target all along
            return observe(k, x, y, carrying=9, carrying_colour=BLUE)
        return observe(k, x, y, targets=[(1, RED, 10.3, 10.0)] if k == 0 else [])

    for k in range(50):
        bus.step(k, obs)
    assert responses(bus.sent) == []
    assert robots[0].known == set()


def test_a_taught_robot_picks_the_target_it_asked_about_when_its_wait_ends(brains):
    i = brains("robot_1", "I", REFERENCE)
    target = [(7, RED, 10.3, 10.0)]
    _, outbox, _ = i.step(observe(0, targets=target), [])
    answer = response_to(queries(outbox)[0], handler_string(RED, reach=REFERENCE.pick_reach,
                                                            radius=REFERENCE.deliver_radius))
    _, _, states = i.step(observe(1, targets=target), [answer])
    assert [s.event for s in states] == ["graft"]
    assert i.known == {RED}
    actions = [i.step(observe(k, targets=target), [])[0].action for k in range(2, 504)]
    assert ACTION_PICK not in actions[:500]
    assert actions[500] == ACTION_PICK  # step 502: the wait is over


# ------------------------------------------------------------------ memory


def test_memory_size_is_a_refusing_cap_on_all_known_colours(brains):
    capped = dataclasses.replace(REFERENCE, memory_size=2)
    r = brains("robot_3", "R", capped)  # red innate: one learned colour fits
    for colour, step in ((GREEN, 0), (BLUE, 2000)):
        _, outbox, _ = r.step(observe(step, targets=[(40 + colour, colour, 10.3, 10.0)]), [])
        answer = response_to(queries(outbox)[0], handler_string(colour))
        _, _, states = r.step(observe(step + 1), [answer])
        if colour == GREEN:
            assert [s.event for s in states] == ["graft"]
        else:
            assert [s.event for s in states] == ["reject"]
            assert "memory full" in states[0].reason
    assert r.known == {RED, GREEN}
    assert r.counts["evicted"] == 0


def test_idle_forgetting_counts_random_walk_ticks_and_drops_all_learned_colours_at_once(brains):
    short = dataclasses.replace(REFERENCE, memory_duration=300)
    i = brains("robot_1", "I", short)
    _, outbox, _ = i.step(observe(0, targets=[(50, RED, 10.3, 10.0)]), [])
    i.step(observe(1), [response_to(queries(outbox)[0], handler_string(RED))])
    i.learning.learn(parse(handler_string(GREEN)), GREEN, 1, [], "passive")  # a second learned colour
    assert i.known == {RED, GREEN}
    forgot = []
    for k in range(2, 1200):
        _, _, states = i.step(observe(k), [])
        forgot += [(s.step, s.event_colour) for s in states if s.event == "forget"]
    # No walking during the wait (steps 1..501): 300 walk ticks end at step 801.
    assert forgot == [(801, RED), (801, GREEN)]
    assert i.known == set()
    assert i.idle_walk < 400


def test_a_pickup_resets_the_idle_clock(brains):
    short = dataclasses.replace(REFERENCE, memory_duration=300)
    r = brains("robot_2", "R", short)
    r.idle_walk = 299
    r.step(observe(5, carrying=3, carrying_colour=RED), [])
    assert r.idle_walk == 0
