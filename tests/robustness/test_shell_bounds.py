"""Bounds in the ROS shell that need no DDS to check (issue 24, defects 5 and 6)."""

from __future__ import annotations

import pytest


def test_a_recorder_needs_the_trials_length():
    """Defect 5: RecordNode(iterations=None) became 2**62 steps, which the audit would have looped over."""
    from ephem_analysis.record_node import RecordNode

    for bad in (None, 0, True, 2.5):
        with pytest.raises(ValueError, match="iterations must be a positive int"):
            RecordNode(None, ["robot_0"], 0.1, bad)


def test_the_wait_for_acknowledgements_is_one_bound_for_all_publishers(monkeypatch):
    """Defect 6: the world waited up to 4 x ACK_WAIT, one full wait per publisher, not ACK_WAIT in all."""
    from ephem_core.ros import spin

    now = [100.0]
    monkeypatch.setattr(spin.time, "monotonic", lambda: now[0])
    given: list[float] = []

    class NeverAcked:
        def wait_for_all_acked(self, timeout) -> bool:
            seconds = timeout.nanoseconds / 1e9
            given.append(seconds)
            now[0] += seconds  # it waits its whole timeout
            return False

    class Acked:
        def wait_for_all_acked(self, timeout) -> bool:
            given.append(timeout.nanoseconds / 1e9)
            now[0] += 1.0
            return True

    assert spin.wait_all_acked([Acked(), Acked()], 10.0) is True
    assert given == [10.0, 9.0]
    given.clear()
    started = now[0]
    assert spin.wait_all_acked([Acked(), NeverAcked(), NeverAcked(), NeverAcked()], 10.0) is False
    # The bound was spent: the others are looked at without waiting (each one not acknowledged is named).
    assert given == [10.0, 9.0, 0.0, 0.0]
    assert now[0] - started == 10.0
