"""What the viewer and the movie show, computed from a trial's messages (no ROS, no HTTP).

One :class:`ViewModel` is fed the messages of a trial in order, live (the
``view`` node's callbacks) or from a bag (:func:`load_bag`), and turns every
``WorldState`` into a *frame*: a JSON-ready dict of everything drawn at that
step. The page (``static/view.js``) and the movie (``movie.py``) draw frames
and nothing else, so live, replay and movie agree.

A frame (floats rounded to millimetres and milliradians)::

    {"step": 300,
     "robots": [[x, y, theta, known_mask, learned_mask, carried_colour, query_mask], ...],
     "targets": [[x, y, colour], ...],            # free targets only
     "knowledge_pct": 37.5, "delivered": 4, "delivered_by_colour": [1, 2, 1, 0],
     "robots_knowing": [n0, n1, n2, n3, n4]}

``carried_colour`` is 255 when the robot carries nothing; ``query_mask`` has
bit c set while the robot's query for colour c is open (from the query's
step until it grafts or gets a duplicate for c, or ``query_timeout``
iterations pass, as in the brain). Knowledge% is the study's, over the
robots' masks at the frame's step: the same number as the analysis' row
``step + 1``.
"""

from __future__ import annotations


from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from ephem_core.messages import KnowledgeQuery, KnowledgeState, NO_COLOUR, WorldState
from ephem_core.config.trial import TrialSpec

from ephem_core.palette import KNOWLEDGE_RGB, TARGET_RGB, hex_colour, knowledge_pct, popcount

from ephem_analysis.legend import LEGEND
from ephem_analysis.metrics import INNATE

PALETTE = {
    "targets": [hex_colour(c) for c in TARGET_RGB],
    "knowledge": [hex_colour(c) for c in KNOWLEDGE_RGB],
}


def trial_meta(spec: dict[str, Any], mode: str) -> dict[str, Any]:
    """The page's static description of a trial, from ``TrialSpec.to_dict()`` (also a bag's ``ephem.spec``)."""
    trial = TrialSpec.from_dict(spec)
    world = trial.world
    return {
        "mode": mode,
        "name": trial.name,
        "experiment": trial.experiment,
        "condition": trial.condition,
        "trial": trial.trial,
        "seed": trial.seed,
        "iterations": trial.iterations,
        "robots": trial.robot_names,
        "kinds": "".join(trial.kinds),
        "arena": {"width": world.arena_width, "height": world.arena_height, "zone_size": world.zone_size},
        "robot_radius": world.robot_radius,
        "targets_total": int(sum(world.target_counts)),
        "state_period": world.state_period,
        "dt": world.dt,
        "query_timeout": trial.brain.query_timeout,
        "memory_duration": trial.brain.memory_duration,
        "memory_size": trial.brain.memory_size,
        "sharing": trial.brain.sharing,
        "learning_mode": trial.brain.learning_mode,
        "palette": PALETTE,
        "legend": LEGEND,
    }


def _event_total(state: KnowledgeState) -> int:
    return (state.grafted + state.forgotten + state.evicted + state.rejected + state.duplicates
            + state.borrowed + state.released + state.overheard + state.buffer_dropped)


class ViewModel:
    """Knowledge masks and open queries of every robot; frames from world states."""

    def __init__(self, kinds: Sequence[str], query_timeout: int):
        self.kinds = list(kinds)
        self.n = len(self.kinds)
        self.index = {f"robot_{i}": i for i in range(self.n)}
        self.innate = [INNATE[k] for k in self.kinds]
        self.learned = [0] * self.n
        # How each held learned colour was learned (the graft state's reason), and the ebu buffers:
        # the viewer draws passive and buffered learning distinctly from direct learning.
        self.passive = [0] * self.n  # mask of held colours learned by eavesdropping (eu)
        self.buffered = [0] * self.n  # mask of held colours grafted from the buffer (ebu)
        self.buffer = [0] * self.n  # buffer_mask: overheard subtrees waiting in the buffer
        self.learned_by = [[0, 0, 0] for _ in range(self.n)]  # cumulative direct, passive, buffered
        self.order = [-1] * self.n  # event total of the latest KnowledgeState seen, per robot
        self.query_timeout = query_timeout
        self.queries: list[dict[int, int]] = [{} for _ in range(self.n)]  # colour -> step it closes
        self.frames: list[dict[str, Any]] = []

    # ------------------------------------------------------------------ inputs

    def knowledge_state(self, state: KnowledgeState) -> None:
        i = self.index.get(state.robot)
        if i is None:
            return
        total = _event_total(state)
        if total < self.order[i]:
            return  # an older state, read out of order
        self.order[i] = total
        self.innate[i] = state.innate_mask & 0b1111
        self.learned[i] = state.learned_mask & 0b1111
        self.buffer[i] = state.buffer_mask & 0b1111
        self.learned_by[i] = [state.learned_direct, state.learned_passive, state.learned_buffered]
        if state.event == "graft" and 0 <= state.event_colour < 4:
            bit = 1 << state.event_colour
            self.passive[i] = self.passive[i] & ~bit | (bit if state.reason == "passive" else 0)
            self.buffered[i] = self.buffered[i] & ~bit | (bit if state.reason == "buffered" else 0)
        self.passive[i] &= self.learned[i]
        self.buffered[i] &= self.learned[i]
        if state.event in ("graft", "duplicate") and 0 <= state.event_colour < 4:
            self.queries[i].pop(state.event_colour, None)

    def query(self, query: KnowledgeQuery) -> None:
        i = self.index.get(query.asker)
        if i is not None and 0 <= query.colour < 4:
            self.queries[i][query.colour] = query.step + self.query_timeout

    # ----------------------------------------------------------------- outputs

    def known(self) -> list[int]:
        return [a | b for a, b in zip(self.innate, self.learned, strict=True)]

    def frame(self, state: WorldState) -> dict[str, Any]:
        """The frame of ``state`` (appended to :attr:`frames`)."""
        step = state.step
        known = self.known()
        robots = []
        for i in range(min(self.n, len(state.robot_pose) // 3)):
            x, y, theta = state.robot_pose[3 * i: 3 * i + 3]
            carried = state.carrying[i] if i < len(state.carrying) else -1
            colour = state.target_colours[carried] if 0 <= carried < len(state.target_colours) else NO_COLOUR
            colour = colour if 0 <= colour < 4 else NO_COLOUR
            open_queries = self.queries[i]
            for c in [c for c, closes in open_queries.items() if closes <= step]:
                del open_queries[c]
            query_mask = sum(1 << c for c in open_queries)
            robots.append([round(x, 3), round(y, 3), round(theta, 3), known[i], self.learned[i], colour, query_mask,
                           self.passive[i], self.buffered[i], self.buffer[i]])
        # A non-strict zip() and the length bound keep a malformed state (a rogue publisher's) from raising.
        xy = state.target_xy[: 2 * (len(state.target_xy) // 2)]
        free = zip(xy[0::2], xy[1::2], state.target_colours, state.target_status, strict=False)
        targets = [[round(x, 3), round(y, 3), c] for x, y, c, status in free if status == 0 and 0 <= c < 4]
        histogram = [0] * 5
        for mask in known:
            histogram[popcount(mask)] += 1
        frame = {
            "step": step,
            "robots": robots,
            "targets": targets,
            "knowledge_pct": round(knowledge_pct(known), 3),
            "delivered": int(sum(state.delivered)),
            "delivered_by_colour": [int(v) for v in state.delivered],
            "robots_knowing": histogram,
            # cumulative subtrees learned by asking, by eavesdropping (eu) and from the buffer (ebu)
            "learned_by": [sum(robot[k] for robot in self.learned_by) for k in range(3)],
        }
        self.frames.append(frame)
        return frame


def frames_from_messages(model: ViewModel, messages: Iterable[tuple[str, Any]]) -> list[dict[str, Any]]:
    """Feed ``(topic, message)`` pairs in step order (world states last within their step); the frames."""
    for _topic, message in messages:
        if isinstance(message, WorldState):
            model.frame(message)
        elif isinstance(message, KnowledgeState):
            model.knowledge_state(message)
        elif isinstance(message, KnowledgeQuery):
            model.query(message)
    return model.frames


def load_bag(path: str | Path) -> tuple[dict[str, Any], list[dict[str, Any]], int]:
    """(meta, frames, steps recorded) of a bag, for the replay and the movie."""
    from ephem_analysis.bags import iter_messages, read_info

    info = read_info(path)
    meta = trial_meta(info["spec"], "replay")
    meta["bag"] = str(path)
    wanted = {"/world/state", "/knowledge/query", "/clock"} | {f"/{r}/knowledge" for r in meta["robots"]}
    messages: list[tuple[int, int, int, Any]] = []  # (step, world state last, order read, message)
    last_clock = -1
    for number, (topic, _stamp, message) in enumerate(iter_messages(path, wanted)):
        if topic == "/clock":
            last_clock = max(last_clock, int(message))
            continue
        # Within a step, knowledge and queries first, then the world state of that step.
        messages.append((message.step, 1 if isinstance(message, WorldState) else 0, number, message))
    messages.sort(key=lambda m: m[:3])
    model = ViewModel(meta["kinds"], meta["query_timeout"])
    frames = frames_from_messages(model, ((type(m).__name__, m) for *_, m in messages))
    steps = max(last_clock + 1, frames[-1]["step"] + 1 if frames else 0)
    meta["steps_recorded"] = steps
    return meta, frames, steps
