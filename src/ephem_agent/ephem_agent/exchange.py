"""The exchange protocol of one robot: its queries, the answers it owes and expects. Pure, no py_trees.

The brain asks this state machine what to send and whether a message it
heard concerns it; it builds and reads the messages itself. The rules
(docs/brain.md, "The exchange"):

- **Asking.** A query per colour; no second one while it is open, nor during
  the same sighting after it expired (``sighted``: colours asked about whose
  targets are still in view).
- **Open window.** A query is open ``query_timeout`` iterations and is
  announced again, same id, every ``query_repeat_period`` iterations while
  unanswered.
- **Answering.** A robot answers a query (asker, id) at most once.
- **One answer.** The first valid answer closes the query; later ones are
  *late* (counted, dropped); an answer to no query we asked is *unsolicited*.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

from ephem_core.config.brain import BrainConfig

MAX_REMEMBERED_QUERIES = 64  # query ids kept to tell late answers from unsolicited ones

OPEN, LATE, UNSOLICITED = "open", "late", "unsolicited"


@dataclass(slots=True)
class OpenQuery:
    """One of our questions, from its first announcement until answered or expired."""

    query_id: int
    colour: int
    expires: int  # first step at which the query is closed unanswered
    next_announce: int  # step of its next repeat


class QueryBook:
    """One robot's open queries, the ids it asked recently, and the queries it has answered."""

    def __init__(self, config: BrainConfig):
        self.timeout = config.query_timeout
        self.repeat_period = config.query_repeat_period
        self.check_period = config.check_period
        self.queries: dict[int, OpenQuery] = {}  # open queries by colour
        # A step at or before which no open query expires or is due to be announced again (a lower
        # bound: closing a query leaves it, due() makes it exact), so that a step with open
        # queries but nothing due for them skips both scans.
        self.query_due = 0
        self.asked: OrderedDict[int, int] = OrderedDict()  # query id -> colour, recent ones
        self.sighted: set[int] = set()  # colours asked about during their current sighting
        self.answered: dict[tuple[str, int], int] = {}  # (asker, query id) we answered -> step to forget it
        self.late_answers = 0  # answers to our queries after the first (or after expiry): dropped
        self.repeats_sent = 0  # announcements of open queries after their first
        self.counter = 0  # our last query id

    # ------------------------------------------------------------ our queries

    def expire(self, step: int) -> None:
        """Close the queries whose lifetime has passed, forget old answered ones."""
        if self.queries and self.query_due <= step:
            for colour in [c for c, q in self.queries.items() if q.expires <= step]:
                del self.queries[colour]
        if self.answered and step % self.check_period == 0:
            self.answered = {key: until for key, until in self.answered.items() if until > step}

    def may_ask(self, colour: int) -> bool:
        return colour not in self.queries and colour not in self.sighted

    def ask(self, colour: int, step: int) -> OpenQuery:
        """Open a query for ``colour``; the caller announces it."""
        self.counter += 1
        query = OpenQuery(self.counter, colour, step + self.timeout, step + self.repeat_period)
        self.queries[colour] = query
        self.query_due = min(self.query_due, query.expires, query.next_announce)
        self.sighted.add(colour)
        self.asked[query.query_id] = colour
        while len(self.asked) > MAX_REMEMBERED_QUERIES:
            self.asked.popitem(last=False)
        return query

    def due(self, step: int) -> list[OpenQuery]:
        """The open queries to announce again now (their next repeat is then scheduled)."""
        if not self.queries or self.query_due > step:
            return []
        out = []
        for query in self.queries.values():
            if query.next_announce <= step:
                query.next_announce = step + self.repeat_period
                out.append(query)
        self.repeats_sent += len(out)
        self.query_due = min(min(q.expires, q.next_announce) for q in self.queries.values())
        return out

    def in_view(self, colours: list[int]) -> None:
        """A colour out of view: its next sighting is a new meeting."""
        if self.sighted:
            self.sighted.intersection_update(colours)

    def classify(self, colour: int, query_id: int) -> str:
        """Whether an answer addressed to us answers an open query, a closed one (late) or none."""
        open_query = self.queries.get(colour) if 0 <= colour < 4 else None
        if open_query is not None and open_query.query_id == query_id:
            return OPEN
        if self.asked.get(query_id) == colour:
            self.late_answers += 1
            return LATE
        return UNSOLICITED

    def settle(self, colour: int) -> None:
        """The colour is answered or known now: close its query; if forgotten in view, ask again."""
        self.queries.pop(colour, None)
        self.sighted.discard(colour)

    def open_count(self, besides: int = -1) -> int:
        """Open queries, those for ``besides`` not counted."""
        return sum(1 for c in self.queries if c != besides)

    # -------------------------------------------------------- others' queries

    def owe_answer(self, asker: str, query_id: int, step: int) -> bool:
        """Whether we still owe query (asker, id) an answer; if so it is marked answered."""
        key = (asker, query_id)
        if key in self.answered:
            return False  # each robot answers a query once, however often it is announced
        # A query is open query_timeout iterations from its first announcement,
        # which was at or before this one: forgetting it this long after is safe.
        self.answered[key] = step + self.timeout
        return True


# ---------------------------------------------------------------------------
# The reference's pauses (KTBT-MECHANISMS.md section 2, "Window")

QUERY, TEACH, DELIVERY = "query", "teach", "delivery"


class Pause:
    """The wait and cooldown that follow a query, a teaching act and a delivery.

    Started at step ``k``, the robot *waits* (stands still, unless avoiding a
    collision) during steps ``k + 1 .. k + wait``, then *cools down* (walks
    with target sensing off) during the next ``cooldown`` steps. A query's
    window is its wait: the robot is *requesting* while it waits after asking,
    *teaching* while it waits after teaching. Nothing cuts a pause short, an
    answer included. ``wait`` and ``cooldown`` 0 is no pause at all.
    """

    __slots__ = ("cooldown", "cool_until", "reason", "wait", "wait_until")

    def __init__(self, wait: int, cooldown: int):
        self.wait = wait
        self.cooldown = cooldown
        self.wait_until = -1  # last step of the current wait
        self.cool_until = -1  # last step of the current cooldown
        self.reason = ""  # QUERY, TEACH or DELIVERY: what started the current pause

    def start(self, step: int, reason: str) -> None:
        self.wait_until = step + self.wait
        self.cool_until = self.wait_until + self.cooldown
        self.reason = reason

    def waiting(self, step: int) -> bool:
        return step <= self.wait_until

    def cooling(self, step: int) -> bool:
        return self.wait_until < step <= self.cool_until

    def paused(self, step: int) -> bool:
        """Waiting or cooling down: the robot neither asks nor teaches."""
        return step <= self.cool_until

    def requesting(self, step: int) -> bool:
        return self.reason == QUERY and self.waiting(step)

    def sensing(self, step: int) -> bool:
        """Whether a target entering range is seen (off during the cooldown)."""
        return not self.cooling(step)


def first_requester(queries: list[tuple[str, int]], in_range: Callable[[str], bool]) -> tuple[str, int] | None:
    """The requester a free teacher serves: the first in canonical order (lowest robot id) in range.

    ``queries`` are (asker, colour) in canonical order. The reference's teacher
    takes the first requester of its range list, whatever colour it asked
    for, and teaches it only if it knows that colour (the caller's test). The
    range list's order is Unity's order of entering range, which ephem cannot
    reproduce step for step; the lowest robot id is the deterministic rule.
    """
    for asker, colour in queries:
        if in_range(asker):
            return asker, colour
    return None
