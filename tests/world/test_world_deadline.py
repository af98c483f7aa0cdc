"""The world's command deadline (ephem_world.world_node.step_overdue): late robots, not a frozen world."""

from __future__ import annotations

from ephem_world.world_node import FROZEN, TICK, step_overdue


def test_a_robot_late_past_the_timeout_is_overdue():
    assert step_overdue(now=12.0, step_started=10.0, previous_tick=12.0 - TICK, command_timeout=1.5)
    assert not step_overdue(now=11.0, step_started=10.0, previous_tick=11.0 - TICK, command_timeout=1.5)


def test_a_tick_after_the_world_itself_stood_still_ends_no_step():
    # The world did not run for 2 s (a blocked publish): the commands that came meanwhile are still queued
    # behind this tick, so it waits for the next one instead of declaring every robot missing.
    assert not step_overdue(now=12.0, step_started=9.0, previous_tick=10.0, command_timeout=1.5)
    assert step_overdue(now=12.0 + TICK, step_started=9.0, previous_tick=12.0, command_timeout=1.5)
    assert FROZEN > 10 * TICK
