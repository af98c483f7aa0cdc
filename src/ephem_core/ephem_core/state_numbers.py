"""A robot's knowledge states by their own numbers (``KnowledgeState.seq``): which ones a recording lacks.

Each robot numbers its states 0, 1, 2, ... in the order it makes them (its
shell does, in both backends: ``ephem_core.messages.numbered``). A number
missing from a recording between two recorded ones is a state lost on the
way; numbers below the first recorded one were published before the
recorder had the robot's writer (``ephem_core.integrity`` names the two
apart).
"""

from __future__ import annotations

from collections.abc import Container, Mapping
from dataclasses import dataclass

from ephem_core.messages import robot_index

__all__ = ["StateGap", "by_robot", "gaps"]


@dataclass(frozen=True)
class StateGap:
    """Knowledge states ``first``..``last`` (their numbers) not recorded, between the states of two steps."""

    first: int
    last: int
    after: int  # the step of the state numbered first - 1 (-1: none recorded)
    before: int  # the step of the state numbered last + 1

    def describe(self) -> str:
        states = f"state {self.first}" if self.first == self.last else f"states {self.first}-{self.last}"
        where = f"between steps {self.after} and {self.before}" if self.after >= 0 else f"before step {self.before}"
        return f"{states}, {where}"


def gaps(steps: Mapping[int, int]) -> list[StateGap]:
    """The runs of numbers missing below the highest recorded one; ``steps``: number -> its state's step."""
    if not steps:
        return []
    out: list[StateGap] = []
    first = -1
    for n in range(max(steps) + 1):
        if n not in steps:
            first = n if first < 0 else first
        elif first >= 0:
            out.append(StateGap(first, n - 1, steps.get(first - 1, -1), steps[n]))
            first = -1
    return out


def by_robot(numbers: Mapping[str, Mapping[int, int]], restarted: Container[int], matched_late: Container[str]
             ) -> tuple[dict[str, list[StateGap]], dict[str, list[StateGap]]]:
    """(lost, before the match): per robot, the gaps in its recorded numbers (``numbers``: robot -> number -> step).

    A number missing between two recorded ones is a state lost in the trial. Numbers missing below a
    robot's first recorded one were published before the recorder had that robot's writer: named apart
    when the recorder matched the writer only once the trial was under way (``matched_late``), a loss
    otherwise. A robot the world declared missing (its index in ``restarted``) may have been restarted,
    numbering from 0 again: its numbers are not judged.
    """
    lost: dict[str, list[StateGap]] = {}
    early: dict[str, list[StateGap]] = {}
    for name in sorted(numbers):
        if robot_index(name) in restarted:
            continue
        found = gaps(numbers[name])
        if found and found[0].first == 0 and name in matched_late:
            early[name] = found[:1]
            found = found[1:]
        if found:
            lost[name] = found
    return lost, early
