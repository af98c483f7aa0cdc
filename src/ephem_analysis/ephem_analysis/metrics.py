"""The study's metrics, computed from the message stream of a trial.

One accumulator serves both paths: the ``inproc`` engine feeds it the
messages as it produces them, and the offline analysis feeds it the same
messages read back from a bag. So "live" and "from the bag" agree by
construction, and a test checks the bag round trip.

Row ``i`` (i = 0, 100, 200, ..., iterations) describes the swarm after
``i`` iterations, i.e. after steps ``0 .. i-1``; row 0 is the initial state
(innate knowledge only). A message stamped with step ``s`` counts in every
row ``i > s``.

Columns: per-colour and total deliveries, robots holding each colour,
Knowledge% = (R_k + G_k + Y_k + B_k) / (4 N) * 100, robots knowing 0..4
colours, the swarm's protocol counters (summed over robots), the learning
modes' counters (direct, buffered and passive learning, qra borrowings, the
ebu buffer's traffic) and ``buffer_occupancy``, the subtrees in all buffers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ephem_core.integrity import state_order
from ephem_core.knowledge_chain import MAX_PER_STEP
from ephem_core.messages import (
    COLOUR_LETTERS,
    DELIVERY,
    KnowledgeMessage,
    KnowledgeQuery,
    KnowledgeState,
    WorldEvent,
    sender_of,
)

# Counted from the knowledge topics themselves (a robot's state is only
# republished when its knowledge changes, so its send counters can be stale).
TRAFFIC = ("queries_sent", "responses_sent")
# Taken from each robot's latest KnowledgeState.
COUNTERS = ("grafted", "forgotten", "evicted", "rejected", "duplicates")
# The learning modes' counters (docs/brain.md), also from each robot's latest state.
LEARNING = ("learned_direct", "learned_buffered", "learned_passive", "borrowed", "released", "overheard",
            "buffer_dropped")
COLUMNS = (
    ["iteration"]
    + [f"delivered_{c}" for c in COLOUR_LETTERS]
    + ["delivered"]
    + [f"know_{c}" for c in COLOUR_LETTERS]
    + ["knowledge_pct"]
    + [f"robots_knowing_{n}" for n in range(5)]
    + list(TRAFFIC)
    + list(COUNTERS)
    + list(LEARNING)
    + ["buffer_occupancy"]
)

INNATE = {"I": 0b0000, "M": 0b1111, "R": 0b0001, "G": 0b0010, "Y": 0b0100, "B": 0b1000}


# The most a robot's counter can grow in one step (a robot grafts, forgets or
# evicts at most one subtree per colour per step; refusals and duplicates are
# bounded by the messages a step can carry). A state claiming more is not the
# robot's (a forged KnowledgeState once set `grafted` to 4294967318): refused
# and counted in `refused`, never taken as the largest total.


def _event_total(state: KnowledgeState) -> int:
    # Strictly increases with every knowledge event of one robot: orders a
    # robot's states within one step whatever order a bag returns them in.
    # (the learned_* counters only split ``grafted``; the others are events of their own)
    return state_order(state)


@dataclass
class MetricsAccumulator:
    kinds: list[str]  # kind of robot_0, robot_1, ...
    iterations: int
    sample_period: int = 100
    rows: list[dict[str, float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        n = len(self.kinds)
        self.known = [INNATE[k] for k in self.kinds]
        self.order = [-1] * n
        self.counters = [[0] * len(COUNTERS + LEARNING) for _ in range(n)]
        self.buffers = [0] * n  # buffer_mask per robot
        self.delivered = [0, 0, 0, 0]
        self.traffic = [0, 0]
        self.query_ids: list[set[int]] = [set() for _ in range(n)]  # query ids counted, per robot
        self.next_row = 0
        self.index = {f"robot_{i}": i for i in range(n)}
        self.state_step = [0] * n  # step of each robot's latest state
        self.delivered_targets: set[int] = set()  # a target is delivered once
        self.slots: set[tuple[int, int, int]] = set()  # (sender, step, seq) of the messages counted
        self.refused: dict[str, int] = {}  # what the accumulator would not count, by reason

    def _rows_through(self, step: int) -> None:
        """Emit every row i <= step (it excludes messages of step ``step`` and later)."""
        while self.next_row <= min(step, self.iterations):
            self.rows.append(self._row(self.next_row))
            self.next_row += self.sample_period

    def knowledge_state(self, state: KnowledgeState) -> None:
        self._rows_through(state.step)
        i = self.index.get(state.robot)
        if i is None:
            return  # not a robot of this trial (e.g. a rogue publisher)
        problem = self._implausible(i, state)
        if problem:
            self.refused[problem] = self.refused.get(problem, 0) + 1
            return
        total = _event_total(state)
        if total < self.order[i]:
            return  # an older state of the same step, read out of order
        self.order[i] = total
        self.state_step[i] = max(self.state_step[i], state.step)
        self.known[i] = state.innate_mask | state.learned_mask
        self.counters[i] = [getattr(state, name) for name in COUNTERS + LEARNING]
        self.buffers[i] = state.buffer_mask

    def _implausible(self, i: int, state: KnowledgeState) -> str:
        """Why robot i could not have published this state after its previous ones ("" if it could)."""
        steps = max(1, state.step - self.state_step[i] + 1)
        for j, name in enumerate(COUNTERS):
            value, before = getattr(state, name), self.counters[i][j]
            if value < before and state.step > self.state_step[i]:
                return f"knowledge state: {name} went down"
            if value - before > MAX_PER_STEP[name] * steps:
                return f"knowledge state: {name} grew faster than a robot can"
        return ""

    def knowledge_message(self, message: KnowledgeMessage) -> None:
        self._rows_through(message.step)
        i = self.index.get(sender_of(message))
        if i is None:
            return  # messages of rogue publishers do not count
        if isinstance(message, KnowledgeQuery):
            # An open query is announced again under the same id: a query
            # counts once, at its first announcement.
            if message.query_id in self.query_ids[i]:
                return
            self.query_ids[i].add(message.query_id)
            self.traffic[0] += 1
        else:
            slot = (i, message.step, message.seq)
            if slot in self.slots:  # a second response in one robot's slot: the first was counted
                self.refused["knowledge message: repeated sender, step and seq"] = (
                    self.refused.get("knowledge message: repeated sender, step and seq", 0) + 1)
                return
            self.slots.add(slot)
            self.traffic[1] += 1

    def world_event(self, event: WorldEvent) -> None:
        self._rows_through(event.step)
        if event.kind == DELIVERY and 0 <= event.colour < 4:
            if event.target in self.delivered_targets:  # forged: a target is delivered once
                self.refused["world event: target delivered twice"] = (
                    self.refused.get("world event: target delivered twice", 0) + 1)
                return
            self.delivered_targets.add(event.target)
            self.delivered[event.colour] += 1

    def finish(self) -> list[dict[str, float]]:
        self._rows_through(self.iterations)
        return self.rows

    def _row(self, iteration: int) -> dict[str, float]:
        n = len(self.kinds)
        know = [sum(1 for mask in self.known if mask >> c & 1) for c in range(4)]
        histogram = [0] * 5
        for mask in self.known:
            histogram[bin(mask & 0b1111).count("1")] += 1
        totals = [sum(robot[j] for robot in self.counters) for j in range(len(COUNTERS + LEARNING))]
        row: dict[str, float] = {"iteration": iteration}
        for c, letter in enumerate(COLOUR_LETTERS):
            row[f"delivered_{letter}"] = self.delivered[c]
        row["delivered"] = sum(self.delivered)
        for c, letter in enumerate(COLOUR_LETTERS):
            row[f"know_{letter}"] = know[c]
        row["knowledge_pct"] = 100.0 * sum(know) / (4 * n) if n else 0.0
        for k in range(5):
            row[f"robots_knowing_{k}"] = histogram[k]
        for name, total in zip(TRAFFIC, self.traffic, strict=True):
            row[name] = total
        for name, total in zip(COUNTERS + LEARNING, totals, strict=True):
            row[name] = total
        row["buffer_occupancy"] = sum(bin(mask & 0b1111).count("1") for mask in self.buffers)
        return row
