"""The agents process's lockstep barrier (ephem_agent.barrier), without DDS."""

from __future__ import annotations

from ephem_agent.barrier import Barrier
from ephem_agent.inbox import LATE, NOT_ANNOUNCED, REPEATED
from ephem_core.messages import KnowledgeQuery, Observation

NAMES = ["robot_0", "robot_1", "robot_2"]


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def observation(step: int, sent: list[int]) -> Observation:
    return Observation(step, sum(sent), 0.0, 0.0, 0.0, -1, 255, [], [], [], [], list(sent))


def query(sender: str, step: int, seq: int) -> KnowledgeQuery:
    return KnowledgeQuery(step, seq, seq, sender, 0.0, 0.0, 0)


def barrier(timeout: float = 5.0) -> tuple[Barrier, Clock]:
    clock = Clock()
    return Barrier(NAMES, timeout, clock), clock


def test_robots_step_once_every_announced_message_is_held():
    b, _ = barrier()
    for i in range(3):
        assert b.observe(i, observation(4, [1, 0, 2])) == ""
    assert b.ready() == []
    assert b.hear(query("robot_2", 3, 2), "robot_2") == ""
    assert b.hear(query("robot_0", 3, 1), "robot_0") == ""
    assert b.ready() == []  # robot_2's first message is still out
    assert b.hear(query("robot_2", 3, 1), "robot_2") == ""
    [release] = b.ready()
    assert [i for i, _ in release.robots] == [0, 1, 2]
    assert not release.timed_out
    assert sorted((m.asker, m.seq) for m in release.messages) == [("robot_0", 1), ("robot_2", 1), ("robot_2", 2)]
    assert release.refusals == []
    assert b.pending == {}
    assert b.ready() == []


def test_the_released_messages_are_in_canonical_order_whatever_their_arrival():
    """Sorted once for the process (Inbox.take): each robot's brain is told they are in order."""
    names = [f"robot_{i}" for i in range(11)]
    b = Barrier(names, 5.0, Clock())
    sent = [0] * 11
    sent[10], sent[2] = 2, 1
    b.observe(0, observation(4, sent))
    for sender, seq in [("robot_10", 2), ("robot_2", 1), ("robot_10", 1)]:
        assert b.hear(query(sender, 3, seq), sender) == ""
    [release] = b.ready()
    assert [(m.asker, m.seq) for m in release.messages] == [("robot_2", 1), ("robot_10", 1), ("robot_10", 2)]


def test_a_step_without_messages_releases_at_once_and_a_repeat_observation_is_ignored():
    b, _ = barrier()
    b.observe(0, observation(0, [0, 0, 0]))
    [release] = b.ready()
    assert release.step == 0
    assert release.messages == []
    assert b.observe(0, observation(0, [0, 0, 0])) == ""  # a repeat: nothing pending
    assert b.pending == {}
    assert "ahead" in b.observe(0, observation(5, [0, 0, 0]))  # more than one step after the last


def test_unannounced_and_repeated_messages_are_refused_and_the_step_still_runs():
    b, _ = barrier()
    b.observe(0, observation(2, [1, 0, 0]))
    assert b.hear(query("robot_0", 1, 1), "robot_0") == ""
    assert b.hear(query("robot_0", 1, 1), "robot_0") == REPEATED  # reliable readers deliver once: a replay
    b.observe(1, observation(2, [1, 0, 0]))
    assert b.hear(query("robot_1", 1, 1), "robot_1") == ""  # robot_1 was announced to send nothing
    [release] = b.ready()
    assert [(m.asker, m.seq) for m in release.messages] == [("robot_0", 1)]
    assert release.refusals == [(NOT_ANNOUNCED, 1)]


def test_messages_outside_the_window_are_refused():
    b, _ = barrier()
    b.observe(0, observation(5, [0, 0, 0]))
    assert "outside" in b.hear(query("robot_1", 2, 1), "robot_1")
    assert b.hear(query("robot_1", 5, 1), "robot_1") == ""  # a robot one step ahead: kept for step 6


def test_the_barrier_times_out_after_its_timeout_and_says_what_it_held():
    b, clock = barrier(timeout=2.0)
    b.observe(0, observation(3, [2, 0, 0]))
    b.hear(query("robot_0", 2, 1), "robot_0")
    clock.now = 2.0
    assert b.ready() == []  # not more than the timeout yet
    clock.now = 2.01
    [release] = b.ready()
    assert release.timed_out
    assert (release.held, release.expected) == (1, 2)
    assert b.timeouts == 1
    # The missing message, after its step ran: outside the steps the process collects now.
    assert "outside" in b.hear(query("robot_0", 2, 2), "robot_0")
    b.observe(0, observation(4, [0, 0, 0]))
    [release] = b.ready()
    assert not release.timed_out


def test_a_late_message_of_a_step_already_taken_is_refused_as_late():
    b, _ = barrier()
    b.observe(0, observation(3, [0, 0, 0]))
    assert b.hear(query("robot_1", 3, 1), "robot_1") == ""  # robot_1 one step ahead, stamped 3
    b.ready()  # step 3 taken (stamp 2)
    b.observe(0, observation(4, [0, 1, 0]))
    assert b.hear(query("robot_1", 3, 1), "robot_1") == REPEATED
    b.inbox.steps.setdefault(2, {})[("robot_2", 1)] = query("robot_2", 2, 1)  # held past its step
    [release] = b.ready()
    assert len(release.messages) == 1
    assert (LATE, 1) in release.refusals


def test_per_robot_observations_arriving_after_their_step_was_taken_get_the_same_messages():
    b, _ = barrier()
    b.observe(0, observation(7, [1, 0, 0]))
    b.hear(query("robot_0", 6, 1), "robot_0")
    [first] = b.ready()
    b.observe(2, observation(7, [1, 0, 0]))  # robot_2's observation of the same step, later
    [second] = b.ready()
    assert [i for i, _ in second.robots] == [2]
    assert second.messages == first.messages
    assert second.refusals == []


def test_the_world_moving_on_replaces_a_pending_observation_and_keeps_the_clock():
    b, clock = barrier(timeout=1.0)
    b.observe(0, observation(3, [1, 0, 0]))
    clock.now = 0.8
    b.observe(0, observation(4, [0, 0, 0]))  # the world went on without robot_0
    assert b.pending[0].step == 4
    assert b.since == 0.0
    [release] = b.ready()  # step 4's inbox (stamp 3) is complete: nothing was sent in step 3
    assert release.step == 4


def test_host_names_differ_for_different_robot_sets():
    """Defect 7 of issue 24: '--robots 0,5' and '--robots 0-5' were both agents_0_5."""
    from ephem_agent.host_node import host_name
    from ephem_analysis.record_node import HOST_NAME

    assert host_name(list(range(6))) == "agents_0_5"
    assert host_name([0, 5]) == "agents_0_0__5_5"
    assert host_name([0, 1, 2, 7]) == "agents_0_2__7_7"
    many = host_name(list(range(0, 400, 2)))  # 200 runs: spelt out, far over a node name's length
    assert len(many) < 40
    assert many.startswith("agents_0_398_")
    assert many != host_name(list(range(0, 402, 2)))
    for name in ("agents_0_5", "agents_0_0__5_5", many):
        assert HOST_NAME.fullmatch(name)


def test_parse_robots_refuses_a_descending_range():
    """Defect 8 of issue 24: '0,5-2' silently gave [0]."""
    import pytest

    from ephem_agent.agents_main import parse_robots
    from ephem_core.errors import ConfigError

    with pytest.raises(ConfigError, match="'5-2' is empty"):
        parse_robots("0,5-2", 10)
    assert parse_robots("0,2-4", 10) == [0, 2, 3, 4]
