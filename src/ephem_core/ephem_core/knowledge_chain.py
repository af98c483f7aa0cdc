"""Whether each of a robot's recorded knowledge states is one the robot produces in that place.

A robot publishes a ``KnowledgeState`` at every knowledge event (a graft, a
forgetting, a rejection, ...), and each state carries the robot's running
counters (``grafted``, ``forgotten``, ``rejected``, ...). From one state of
a robot to its next, no counter goes down, none grows faster than a robot
can (:data:`MAX_PER_STEP`), and the later state's own event grows its own
counter. A state that breaks this is **out of sequence**: no robot produces
it there, so something foreign was recorded (the trial is perturbed). Such
a state is left out of the chain, so a forgery does not hide the next
genuine state, which is judged against the last good one.

Lost states are not inferred here: each state carries its robot's number
for it (``KnowledgeState.seq``), and the audit names every gap by its
numbers (``ephem_core.state_numbers``, ``ephem_core.integrity``).

A ``spawn`` state begins a robot's chain afresh: a robot whose agents
process died and was restarted begins again at 0 (the world reports the
restart, ``ROBOT_MISSING`` and ``ROBOT_REJOINED``).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from ephem_core.messages import KnowledgeState

__all__ = ["COUNTERS", "EVENT_COUNTER", "MAX_PER_STEP", "Entry", "Gap", "entry", "gaps"]

# The running counters an event moves (learned_direct/buffered/passive split ``grafted`` and are not checked
# apart: bags from before the learning modes have them at 0).
COUNTERS = ("grafted", "forgotten", "evicted", "rejected", "duplicates", "borrowed", "released", "overheard",
            "buffer_dropped")
EVENT_COUNTER = {"graft": "grafted", "forget": "forgotten", "evict": "evicted", "reject": "rejected",
                 "duplicate": "duplicates", "borrow": "borrowed", "release": "released", "buffer": "overheard",
                 "buffer_expire": "buffer_dropped", "buffer_evict": "buffer_dropped"}
NO_CHANGE = ("spawn",)  # the first state of every robot: all counters at 0
# How much a counter can grow in one step (4 colours: at most 4 grafts, forgettings, evictions); refusals and
# duplicates have no bound. A growth beyond this over the steps between two states is a forgery (the metrics
# refuse such a state too, ephem_analysis.metrics).
MAX_PER_STEP = {"grafted": 4, "forgotten": 4, "evicted": 4, "rejected": 1_000_000, "duplicates": 1_000_000}

# What the check keeps of a state: (step, its counters in COUNTERS' order, event). A flood of refusals is a
# flood of states, so an audit holds these small tuples, not the messages.
Entry = tuple[int, tuple[int, ...], str]
ZERO = tuple(0 for _ in COUNTERS)


def entry(state: KnowledgeState) -> Entry:
    return state.step, tuple(int(getattr(state, c)) for c in COUNTERS), state.event


@dataclass(frozen=True)
class Gap:
    """A state of ``robot`` at ``step`` out of sequence: the counter changes its event does not account for."""

    robot: str
    step: int
    changes: tuple[tuple[str, int], ...]  # (counter, change)

    def describe(self) -> str:
        changes = ", ".join(f"{name} {delta:+d}" for name, delta in self.changes)
        return f"{self.robot} (step {self.step}: {changes})"


def _out_of_sequence(event: str, before: tuple[int, ...], after: tuple[int, ...],
                     steps: int) -> tuple[tuple[str, int], ...]:
    """The changes from ``before`` to ``after`` no robot makes with ``event`` (empty: none).

    ``steps``: how many steps the two states span (both counted), what a counter's growth is bounded by.
    """
    deltas = {name: b - a for name, a, b in zip(COUNTERS, before, after, strict=True)}
    impossible = {n: d for n, d in deltas.items() if d < 0 or d > MAX_PER_STEP.get(n, 1_000_000) * steps}
    if impossible:
        return tuple(impossible.items())
    own = EVENT_COUNTER.get(event)  # None: spawn changes nothing; an event this check does not know is not judged
    if own is not None and deltas[own] == 0:
        return ((own, 0),)  # the event did not happen to its own counter
    return ()


def gaps(robot: str, entries: Iterable[Entry]) -> list[Gap]:
    """``robot``'s recorded states (their :func:`entry`, any order, repeats allowed) that are out of sequence.

    A ``spawn`` state begins a chain afresh (a robot restarted after its agents process died begins again
    with every counter at 0; its restart is reported by the world, ROBOT_MISSING).
    """
    ordered = sorted(set(entries), key=lambda e: (e[0], sum(e[1]), e[2]))
    lives: list[list[Entry]] = [[]]
    for e in ordered:
        if e[2] in NO_CHANGE and not any(e[1]) and lives[-1]:
            lives.append([])
        lives[-1].append(e)
    out: list[Gap] = []
    for life in lives:
        after, before = -1, ZERO
        for step, counters, event in life:
            changes = _out_of_sequence(event, before, counters, step - max(0, after) + 1)
            if changes:
                out.append(Gap(robot, step, changes))  # left out: the next state is judged against the last good one
            else:
                after, before = step, counters
    return out
