"""Every robot's observation of a step, and a group of robots' commands, as flat arrays.

The default transport between the world and the robots (docs/lockstep.md)
sends one :class:`ObservationBatch` per step to every agents process and
gets one :class:`CommandBatch` back from each: a handful of messages per
step instead of two per robot, which is what rclpy and DDS charge for (about
11-18 µs per message, whatever its size). The world core builds the batch
with array operations (``ephem_world.sensing``), and
:meth:`ObservationBatch.observations` is the only place where per-robot
:class:`Observation` objects are made, for both backends: what a brain is
handed cannot differ between them.

The arrays may be numpy arrays or ``array.array`` (what rclpy hands out);
both are read through ``tolist()``, which turns every value into a plain
Python int or float, bit for bit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import pairwise
from typing import Any

from ephem_core.messages import Command, Observation

__all__ = ["ObservationBatch", "CommandBatch", "READY"]

READY = 0xFFFFFFFF  # CommandBatch.step of an agents process's hello (ephem_interfaces/CommandBatch.msg)


@dataclass(slots=True)
class ObservationBatch:
    """Field for field ``ephem_interfaces/ObservationBatch`` (docs/interfaces.md)."""

    step: int
    knowledge_expected: int
    pose: Any  # x, y, theta per robot
    carrying: Any  # per robot, -1 when free
    carrying_colour: Any  # per robot, 255 when free
    target_offsets: Any  # n + 1
    target_ids: Any
    target_colours: Any
    target_xy: Any  # pairs
    robot_offsets: Any  # n + 1, counting pairs
    robot_xy: Any  # pairs
    knowledge_sent: Any = field(default_factory=list)  # per robot, set by the world node

    @property
    def n_robots(self) -> int:
        return len(self.carrying)

    def check(self, n_robots: int) -> str:
        """'' when the arrays fit together for ``n_robots`` robots, else what does not."""
        n = n_robots
        if len(self.pose) != 3 * n or len(self.carrying) != n or len(self.carrying_colour) != n:
            return f"per-robot arrays do not have {n} entries"
        for name, offsets, length, width in (("target", self.target_offsets, len(self.target_ids), 1),
                                              ("robot", self.robot_offsets, len(self.robot_xy), 2)):
            if len(offsets) != n + 1 or offsets[0] != 0 or offsets[-1] * width != length:
                return f"{name}_offsets do not span the {name} arrays"
            if any(b < a for a, b in pairwise(offsets)):
                return f"{name}_offsets decrease"
        if len(self.target_colours) != len(self.target_ids) or len(self.target_xy) != 2 * len(self.target_ids):
            return "target arrays differ in length"
        if self.knowledge_sent is not None and len(self.knowledge_sent) not in (0, n):
            return f"knowledge_sent does not have {n} entries"
        return ""

    def observations(self, indices: Sequence[int] | None = None) -> list[Observation]:
        """The observations of robots ``indices`` (default: all), as the brains receive them."""
        pose = self.pose.tolist() if hasattr(self.pose, "tolist") else list(self.pose)
        carrying = _plain(self.carrying)
        colour = _plain(self.carrying_colour)
        t_off, r_off = _plain(self.target_offsets), _plain(self.robot_offsets)
        t_ids, t_col, t_xy = _plain(self.target_ids), _plain(self.target_colours), _plain(self.target_xy)
        r_xy = _plain(self.robot_xy)
        step, expected = int(self.step), int(self.knowledge_expected)
        sent = _plain(self.knowledge_sent)  # one list, shared: no brain changes it
        xs, ys, ths = pose[0::3], pose[1::3], pose[2::3]
        if indices is None:  # every robot: one zip instead of ten indexings per robot (run every step inproc)
            # not strict: each offsets array has one entry more than there are robots (robot i spans
            # offsets[i]:offsets[i + 1]); zip stops at the last robot
            return [Observation(step, expected, x, y, th, c, cc, t_ids[a:b], t_col[a:b], t_xy[2 * a:2 * b],
                                r_xy[2 * ra:2 * rb], sent)
                    for x, y, th, c, cc, a, b, ra, rb in zip(xs, ys, ths, carrying, colour, t_off, t_off[1:],
                                                             r_off, r_off[1:], strict=False)]
        out = []
        for i in indices:
            a, b = t_off[i], t_off[i + 1]
            ra, rb = r_off[i], r_off[i + 1]
            out.append(Observation(step, expected, xs[i], ys[i], ths[i], carrying[i], colour[i], t_ids[a:b],
                                   t_col[a:b], t_xy[2 * a:2 * b], r_xy[2 * ra:2 * rb], sent))
        return out


def _plain(values: Any) -> list[Any]:
    return values.tolist() if hasattr(values, "tolist") else list(values)


@dataclass(slots=True)
class CommandBatch:
    """Field for field ``ephem_interfaces/CommandBatch``: entry j of each array is robot ``robots[j]``'s."""

    step: int
    host: str
    robots: Any
    linear: Any
    angular: Any
    action: Any
    target_id: Any
    knowledge_sent: Any
    states_published: Any

    @classmethod
    def of(cls, step: int, host: str, robots: Sequence[int], commands: Sequence[Command]) -> CommandBatch:
        return cls(step, host, list(robots), [c.linear for c in commands], [c.angular for c in commands],
                   [c.action for c in commands], [c.target_id for c in commands],
                   [c.knowledge_sent for c in commands], [c.states_published for c in commands])

    @classmethod
    def hello(cls, host: str, robots: Sequence[int], readers: Sequence[int]) -> CommandBatch:
        """What an agents process repeats until step 0: these robots are connected and ready.

        ``readers``: per robot, how many readers its knowledge writers have matched (the fewer of its
        query and response writers), in ``knowledge_sent``: the world starts once every robot's writers
        reach every agents process and the recorders (docs/lockstep.md, "Start-up").
        """
        return cls(READY, host, list(robots), [], [], [], [], list(readers), [])

    @property
    def is_hello(self) -> bool:
        return self.step == READY

    def check(self) -> str:
        """'' when every array has an entry per robot (or, in a hello, none), else what is wrong."""
        columns = (self.linear, self.angular, self.action, self.target_id, self.states_published)
        lengths = {len(a) for a in columns}
        if self.is_hello:
            wrong = lengths != {0} or len(self.knowledge_sent) != len(self.robots)
        else:
            wrong = lengths | {len(self.knowledge_sent)} != {len(self.robots)}
        if wrong:
            return f"command batch from {self.host or '?'}: arrays differ in length"
        return ""

    def commands(self) -> list[Command]:
        if self.is_hello:  # knowledge_sent holds the readers per robot then; there is no command
            return []
        step = int(self.step)
        columns = (self.linear, self.angular, self.action, self.target_id, self.knowledge_sent,
                   self.states_published)
        return [Command(step, *values) for values in zip(*(_plain(column) for column in columns), strict=True)]
