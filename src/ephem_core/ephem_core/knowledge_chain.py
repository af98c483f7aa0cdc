"""Whether a robot's recorded knowledge states are all there: each one accounts for one change of its counters.

A robot publishes a ``KnowledgeState`` at every knowledge event (a graft, a
forgetting, a rejection, ...), and each state carries the robot's running
counters (``grafted``, ``forgotten``, ``rejected``, ...). Between two
consecutive states of a robot exactly the counter of the later state's
event grows, by one (``reject``: by the messages refused at once, one or
more), and nothing else does. So a state lost from a recording shows in the
next one: a counter grew by more than the events explain (a robot's
``grafted`` going 4 -> 6 in one "graft" state), without any sequence number
in the message.

Two findings, kept apart:

- **missing**: counters grew by more than the later state's event explains,
  and none went down: states were lost in between (the recording is
  incomplete);
- **out of sequence**: a state no robot produces in that place: a counter
  that goes down, an event whose own counter does not grow, or a counter
  grown faster than a robot can
  (:data:`MAX_PER_STEP`). Something foreign was recorded (the trial is
  perturbed); such states are left out of the chain, so a forgery does not
  pass for a loss.

A ``spawn`` state begins a robot's chain afresh: a robot whose agents
process died and was restarted begins again at 0 (the world reports the
restart, ``ROBOT_MISSING`` and ``ROBOT_REJOINED``). What this cannot see: a
lost ``reject`` state directly followed by another ``reject`` (the number
of messages refused per state is free), and a lost ``spawn`` (it changes
no counter). The final state itself, and states numbered after it, are
checked by the audit by their numbers (``ephem_core.integrity``).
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
# duplicates have no bound. A growth beyond this over the steps between two states is no loss but a forgery
# (the metrics refuse such a state too, ephem_analysis.metrics).
MAX_PER_STEP = {"grafted": 4, "forgotten": 4, "evicted": 4, "rejected": 1_000_000, "duplicates": 1_000_000}

# What the check keeps of a state: (step, its counters in COUNTERS' order, event). A flood of refusals is a
# flood of states, so an audit holds these small tuples, not the messages.
Entry = tuple[int, tuple[int, ...], str]
ZERO = tuple(0 for _ in COUNTERS)


def entry(state: KnowledgeState) -> Entry:
    return state.step, tuple(int(getattr(state, c)) for c in COUNTERS), state.event


@dataclass(frozen=True)
class Gap:
    """Something wrong at the state of ``step``; ``after``: the step of the state before it (-1: none)."""

    robot: str
    after: int
    step: int
    changes: tuple[tuple[str, int], ...]  # (counter, change) the state's event does not account for
    missing: bool  # True: states lost before this one; False: this state is out of sequence (foreign)

    def describe(self) -> str:
        changes = ", ".join(f"{name} {delta:+d}" for name, delta in self.changes)
        if not self.missing:
            return f"{self.robot} (step {self.step}: {changes})"
        where = f"between steps {self.after} and {self.step}" if self.after >= 0 else f"before step {self.step}"
        return f"{self.robot} ({where}: {changes})"


def _judge(event: str, before: tuple[int, ...], after: tuple[int, ...],
           steps: int) -> tuple[tuple[tuple[str, int], ...], bool]:
    """(the changes ``event`` does not explain, whether they say 'missing' rather than 'out of sequence').

    ``steps``: how many steps the two states span (both counted), what lost states could have filled.
    """
    deltas = {name: b - a for name, a, b in zip(COUNTERS, before, after, strict=True)}
    own = EVENT_COUNTER.get(event)
    impossible = {n: d for n, d in deltas.items() if d < 0 or d > MAX_PER_STEP.get(n, 1_000_000) * steps}
    if impossible:
        return tuple(impossible.items()), False
    if own is None:
        return (), True  # spawn changes nothing; an event this check does not know is not judged
    if deltas[own] == 0:
        return ((own, 0),), False  # the event did not happen to its own counter
    extra = tuple((n, d) for n, d in deltas.items() if d and not (n == own and (d == 1 or own == "rejected")))
    return extra, True


def gaps(robot: str, entries: Iterable[Entry]) -> list[Gap]:
    """Where ``robot``'s recorded states (their :func:`entry`, any order, repeats allowed) are not a whole chain.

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
            changes, missing = _judge(event, before, counters, step - max(0, after) + 1)
            if changes:
                out.append(Gap(robot, after, step, changes, missing))
            if missing:  # an out-of-sequence state is left out: the next one is judged against the last good one
                after, before = step, counters
    return out
