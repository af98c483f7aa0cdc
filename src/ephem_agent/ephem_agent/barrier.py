"""The lockstep barrier of one agents process (plain Python, no rclpy; driven by the host node).

An observation for step k says how many knowledge messages each robot sent
in step k - 1 (``knowledge_sent``). The process's host node hears every
knowledge message once, for all its robots, and hands it to :meth:`hear`;
each robot's observation goes to :meth:`observe`. :meth:`ready` then gives
the robots that may step: those whose step's announced messages are all
held, or, after ``timeout`` seconds without them, those whose barrier timed
out (the trial is then perturbed, and says so). Every robot of a step gets
the same messages: each brain's own range rule decides what it hears, as in
the in-process engine (docs/lockstep.md).

With the per-robot transport the observations of one step arrive one by
one: a robot whose observation comes after its step's messages were taken
gets the same messages (:attr:`taken`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from ephem_core import validation
from ephem_core.messages import KnowledgeMessage, Observation

from ephem_agent.inbox import Inbox

__all__ = ["Barrier", "Release"]

Refusals = list[tuple[str, int]]


@dataclass
class Release:
    """Robots that may take their step: ``(index, observation)`` each, and the messages of the step before."""

    step: int
    robots: list[tuple[int, Observation]]
    messages: list[KnowledgeMessage]  # in canonical order (Inbox.take)
    refusals: Refusals = field(default_factory=list)  # for every robot of the process (each heard them)
    timed_out: bool = False
    held: int = 0  # announced messages held (of ``expected``) when the barrier timed out
    expected: int = 0


class Barrier:
    def __init__(self, robot_names: Sequence[str], timeout: float, clock: Callable[[], float] = time.monotonic):
        self.index_of = {name: i for i, name in enumerate(robot_names)}
        self.timeout = timeout
        self.clock = clock
        self.inbox = Inbox()
        self.pending: dict[int, Observation] = {}  # robot index -> its observation, waiting for the messages
        self.last: dict[int, int] = {}  # robot index -> the last step it took
        self.since = 0.0  # when the oldest pending observation began to wait
        self.taken: tuple[int, list[KnowledgeMessage]] | None = None  # (step stamped, its announced messages)
        self.timeouts = 0

    def collecting(self) -> int:
        """The step whose inbox the process collects: the earliest pending one (-1 before any observation)."""
        if self.pending:
            return min(obs.step for obs in self.pending.values())
        return max(self.last.values()) + 1 if self.last else -1

    def hear(self, message: KnowledgeMessage, sender: str) -> str:
        """Hold a checked knowledge message: "" when held, else why it is refused."""
        return self.inbox.add(message, sender, self.collecting())

    def observe(self, index: int, observation: Observation, clock_step: int = -1) -> str:
        """Robot ``index``'s observation: "" when taken or a repeat (ignored), else why it is refused.

        ``clock_step``: the world's newest /clock step (-1: none, the batch transport).
        """
        pending = self.pending.get(index)
        last = max(self.last.get(index, -1), pending.step if pending is not None else -1)
        if observation.step <= last:
            return ""  # a repeat of a step already done or pending (the first one stays)
        problem = validation.observation_window(observation.step, last, clock_step)
        if problem:
            return f"transport: {problem}"
        if not self.pending:
            self.since = self.clock()
        # A newer step while one is pending: the world moved on without this robot; the clock runs on.
        self.pending[index] = observation
        return ""

    def ready(self) -> list[Release]:
        """The robots that may step now (they leave :attr:`pending`), one release per step."""
        out = []
        for step in sorted({obs.step for obs in self.pending.values()}):
            release = self._release(step)
            if release is not None:
                out.append(release)
        return out

    def _release(self, step: int) -> Release | None:
        robots = sorted((i, obs) for i, obs in self.pending.items() if obs.step == step)
        obs = robots[0][1]
        stamp = step - 1
        if self.taken is not None and self.taken[0] == stamp:
            return self._leave(Release(step, robots, self.taken[1]))
        sent, expected, names = obs.knowledge_sent, obs.knowledge_expected, self.index_of
        complete = (self.inbox.held(stamp) >= expected  # cheap first: no scan per arriving message
                    and self.inbox.announced(stamp, sent, names) >= expected)
        timed_out = not complete and self.clock() - self.since > self.timeout
        if not (complete or timed_out):
            return None
        held = self.inbox.announced(stamp, sent, names) if timed_out else expected
        messages, refusals = self.inbox.take(stamp, sent, names)
        self.taken = (stamp, messages)
        if timed_out:
            self.timeouts += 1
        return self._leave(Release(step, robots, messages, refusals, timed_out, held, expected))

    def _leave(self, release: Release) -> Release:
        for index, obs in release.robots:
            del self.pending[index]
            self.last[index] = obs.step
        if self.pending:
            self.since = self.clock()
        return release
