"""The start-up's repair of a match lost on one side (ephem_agent.match_watch), without DDS."""

from __future__ import annotations

from ephem_agent.match_watch import MatchWatch, stall_seconds


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_an_endpoint_stuck_below_the_process_best_is_recreated_after_the_stall():
    clock = FakeClock()
    watch = MatchWatch(stall=15.0, clock=clock)
    assert watch.stuck("robot_1", {"query readers": (201, 201)}) == []
    assert watch.stuck("robot_3", {"query readers": (200, 201)}) == []
    clock.now = 14.9
    assert watch.stuck("robot_3", {"query readers": (200, 201)}) == []
    clock.now = 15.0
    assert watch.stuck("robot_3", {"query readers": (200, 201)}) == ["query readers"]
    # its stall starts again after a recreation; at most RETRIES recreations
    clock.now = 16.0
    assert watch.stuck("robot_3", {"query readers": (200, 201)}) == []
    clock.now = 30.9
    assert watch.stuck("robot_3", {"query readers": (200, 201)}) == []
    clock.now = 31.0
    assert watch.stuck("robot_3", {"query readers": (200, 201)}) == ["query readers"]
    for clock.now in (32.0, 100.0, 1000.0):
        assert watch.stuck("robot_3", {"query readers": (200, 201)}) == []


def test_progress_or_a_count_everybody_shares_is_not_a_lost_match():
    clock = FakeClock()
    watch = MatchWatch(stall=15.0, clock=clock)
    watch.stuck("robot_1", {"query readers": (150, 201)})
    for t, count in [(0.0, 100), (10.0, 110), (20.0, 120), (30.0, 130)]:
        clock.now = t
        assert watch.stuck("robot_2", {"query readers": (count, 201)}) == []  # still moving
    # every robot short by the same (the recorder not started yet): nobody lags, nobody is recreated
    clock.now = 100.0
    for robot in ("robot_4", "robot_5"):
        assert watch.stuck(robot, {"state readers": (0, 1)}) == []
    clock.now = 200.0
    for robot in ("robot_4", "robot_5"):
        assert watch.stuck(robot, {"state readers": (0, 1)}) == []


def test_a_robot_that_has_what_it_needs_is_left_alone_whatever_the_others_see():
    clock = FakeClock()
    watch = MatchWatch(stall=1.0, clock=clock)
    watch.stuck("robot_0", {"query readers": (5, 3)})  # a foreign reader on top: more than needed
    clock.now = 50.0
    assert watch.stuck("robot_1", {"query readers": (3, 3)}) == []
    clock.now = 100.0
    assert watch.stuck("robot_1", {"query readers": (3, 3)}) == []


def test_the_stall_grows_with_the_swarm():
    assert stall_seconds(10) == 15.0
    assert stall_seconds(200) == 15.0
    assert stall_seconds(1000) == 50.0


def test_the_best_count_comes_from_robots_that_connected_too():
    """A robot reports the check at which it connects: the others' last match may be seen only there."""
    clock = FakeClock()
    watch = MatchWatch(stall=15.0, clock=clock)
    for robot in ("robot_1", "robot_2"):  # both short of the recorder first, then connected in one check
        watch.stuck(robot, {"response readers": (200, 201)})
        watch.stuck(robot, {"response readers": (201, 201)})
    watch.stuck("robot_3", {"response readers": (200, 201)})
    clock.now = 15.0
    assert watch.stuck("robot_3", {"response readers": (200, 201)}) == ["response readers"]
    # Had the connecting checks gone unreported, 200 would be the best: no robot would lag.
    blind = MatchWatch(stall=15.0, clock=clock)
    for robot in ("robot_1", "robot_2", "robot_3"):
        blind.stuck(robot, {"response readers": (200, 201)})
    clock.now = 100.0
    assert blind.stuck("robot_3", {"response readers": (200, 201)}) == []
