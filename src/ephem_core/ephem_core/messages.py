"""Plain dataclasses that mirror the ephem_interfaces messages.

The brain and the world speak only these; the ROS shell converts them to and
from the generated message classes (field for field, same names). Keeping the
core free of rclpy lets it run in-process and be unit-tested in microseconds.
Every value is a Python float or int, so it crosses DDS as float64/int and
both backends see bit-identical numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

RED, GREEN, YELLOW, BLUE = 0, 1, 2, 3
COLOURS: tuple[int, ...] = (RED, GREEN, YELLOW, BLUE)
COLOUR_LETTERS = "RGYB"
NO_COLOUR = 255
NO_TARGET = -1

ACTION_NONE, ACTION_PICK, ACTION_DROP = 0, 1, 2


def colour_from_letter(letter: str) -> int:
    index = COLOUR_LETTERS.find(letter)
    if index < 0 or len(letter) != 1:
        raise ValueError(f"unknown colour {letter!r}, expected one of {COLOUR_LETTERS}")
    return index


@dataclass(frozen=True, slots=True)
class KnowledgeQuery:
    step: int
    seq: int
    query_id: int
    asker: str
    x: float
    y: float
    colour: int


@dataclass(frozen=True, slots=True)
class KnowledgeResponse:
    step: int
    seq: int
    query_id: int
    responder: str
    asker: str
    x: float
    y: float
    colour: int
    subtree: str


KnowledgeMessage = KnowledgeQuery | KnowledgeResponse


def sender_of(message: KnowledgeMessage) -> str:
    return message.asker if isinstance(message, KnowledgeQuery) else message.responder


def canonical_order(messages: list[KnowledgeMessage]) -> list[KnowledgeMessage]:
    """The order in which every robot processes one step's knowledge messages.

    By sender name, then by the sender's sequence number (BRIEF section 5).
    Names compare by robot index so robot_10 follows robot_9.
    """
    return sorted(messages, key=lambda m: (robot_sort_key(sender_of(m)), m.seq))


def robot_index(name: str) -> int:
    """The index of ``robot_<i>`` (-1 for any other name)."""
    prefix, _, number = name.rpartition("_")
    return int(number) if prefix == "robot" and number.isdigit() else -1


def robot_sort_key(name: str) -> tuple[int, str]:
    prefix, _, number = name.rpartition("_")
    return (int(number), prefix) if number.isdigit() else (-1, name)


@dataclass(slots=True)
class Observation:
    step: int
    knowledge_expected: int
    x: float
    y: float
    theta: float
    carrying: int = NO_TARGET
    carrying_colour: int = NO_COLOUR
    target_ids: list[int] = field(default_factory=list)
    target_colours: list[int] = field(default_factory=list)
    target_xy: list[float] = field(default_factory=list)  # flat x0, y0, x1, y1, ...
    robot_xy: list[float] = field(default_factory=list)  # flat, other robots in range
    # Per robot, by index: knowledge messages it sent in step - 1 (the lockstep
    # barrier). Last, not third as in the .msg, so positional construction
    # (the world's) stays as it was; the world node fills it, inproc has no use for it.
    knowledge_sent: list[int] = field(default_factory=list)


@dataclass(slots=True)
class Command:
    step: int
    linear: float = 0.0  # m/s, forward
    angular: float = 0.0  # rad/s, counter-clockwise
    action: int = ACTION_NONE
    target_id: int = NO_TARGET
    knowledge_sent: int = 0
    # The KnowledgeStates the robot has published so far (its shell numbers them, ``numbered``): the world
    # announces each robot's last count at the end, and the recorder checks that it holds them all.
    states_published: int = 0


@dataclass(slots=True)
class KnowledgeState:
    step: int
    robot: str
    kind: str
    innate_mask: int
    learned_mask: int
    learned_at: list[int]  # 4 entries, -1 when not held
    event: str
    event_colour: int
    reason: str
    queries_sent: int
    responses_sent: int
    grafted: int
    forgotten: int
    evicted: int
    rejected: int
    duplicates: int
    # Learning modes (docs/brain.md); defaults let bags recorded before them be read.
    learned_direct: int = 0
    learned_buffered: int = 0
    learned_passive: int = 0
    borrowed: int = 0
    released: int = 0
    overheard: int = 0
    buffer_dropped: int = 0
    buffer_mask: int = 0
    # The robot's number for this state, 0, 1, 2, ... in the order it made them (its shell numbers them:
    # ``numbered``): a gap in a recording is a lost state, a first state above 0 one recorded late.
    seq: int = 0

    @property
    def known_mask(self) -> int:
        return self.innate_mask | self.learned_mask


# World-side messages: produced by ephem_world, read by the recorder and analysis.
PICKUP, DELIVERY, COLLISION, ROBOT_MISSING, ROBOT_REJOINED, DROP = 1, 2, 3, 4, 5, 6


@dataclass(frozen=True, slots=True)
class WorldEvent:
    step: int
    kind: int
    robot: int = -1
    other: int = -1
    target: int = -1
    colour: int = NO_COLOUR


@dataclass(slots=True)
class WorldState:
    step: int
    robot_pose: list[float]  # flat x, y, theta per robot
    carrying: list[int]
    target_xy: list[float]
    target_colours: list[int]
    target_status: list[int]  # 0 free, 1 carried, 2 delivered
    delivered: list[int]  # 4 cumulative counts


def numbered(states: list[KnowledgeState], first: int) -> list[KnowledgeState]:
    """``states`` (one robot's, in the order made) numbered ``first``, ``first + 1``, ... (``KnowledgeState.seq``)."""
    return [replace(state, seq=first + i) for i, state in enumerate(states)]
