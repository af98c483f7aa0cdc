"""The robot's py_trees behaviours and the context they act on.

Every behaviour reads the robot's :class:`RobotContext` (observation in,
command out). The context lives on the py_trees blackboard under the
robot's namespace (``/robot_<i>/context``), so many robots can share one
process; each behaviour resolves it once in ``setup`` and keeps the
reference, which keeps blackboard look-ups out of the per-tick path.

Statuses, per behaviour:

========== ========================= ======================= ==========================
behaviour  SUCCESS                   RUNNING                 FAILURE
========== ========================= ======================= ==========================
Ask        never                     never                   always (asks as a side effect)
Avoid      never                     sidestepping            no robot too close ahead, or resting
Sense      carrying / seeing colour  never                   otherwise
Deliver    drop commanded at zone    steering to the zone    not carrying that colour
Fetch      never                     steering / picking      carrying, or none seen
Walk       never                     always                  never
========== ========================= ======================= ==========================

Ask comes first in the tree, so a robot notes every unknown colour it sees
whatever else it does (KT-BT: "an agent facing an unknown set of conditions
broadcasts a question"); the brain decides which of them become queries.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

import py_trees
from py_trees.common import Access, Status

from ephem_core.arena import ArenaGeometry
from ephem_core.config.brain import BrainConfig
from ephem_core.messages import ACTION_DROP, ACTION_NONE, ACTION_PICK, NO_TARGET, Observation

CONTEXT_KEY = "context"


@dataclass(slots=True)
class RobotContext:
    """Everything the behaviours of one robot read and write during a tick."""

    name: str
    config: BrainConfig
    arena: ArenaGeometry
    rng: random.Random
    known: set[int] = field(default_factory=set)  # colours with a subtree (innate or learned)
    obs: Observation | None = None
    # The command being built by this tick.
    linear: float = 0.0
    angular: float = 0.0
    action: int = ACTION_NONE
    target_id: int = NO_TARGET
    # Side outputs of this tick.
    asked: list[int] = field(default_factory=list)  # unknown colours seen (Ask)
    sensed: set[int] = field(default_factory=set)  # colours whose condition held (Sense)
    # Random-walk state.
    walk_countdown: int = 0
    walk_turn: float = 0.0
    # Avoid state: consecutive steps spent sidestepping, and steps left in
    # which robots ahead are ignored after sidestepping too long.
    avoid_run: int = 0
    avoid_rest: int = 0

    def reset_command(self) -> None:
        self.linear = 0.0
        self.angular = 0.0
        self.action = ACTION_NONE
        self.target_id = NO_TARGET
        self.asked.clear()
        self.sensed.clear()

    def steer_to(self, tx: float, ty: float, speed: float | None = None) -> float:
        """Point the command at (tx, ty); returns the distance to it."""
        obs = self.obs
        dx, dy = tx - obs.x, ty - obs.y
        error = _wrap(math.atan2(dy, dx) - obs.theta)
        # Turn within one step at most; drive only when roughly facing the goal.
        dt_turn = self.config.max_turn
        self.angular = max(-dt_turn, min(dt_turn, error * 100.0))
        cruise = self.config.cruise_speed if speed is None else speed
        self.linear = cruise * max(0.0, math.cos(error))
        return math.hypot(dx, dy)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class RobotBehaviour(py_trees.behaviour.Behaviour):
    """A behaviour that acts on its robot's context, found on the blackboard."""

    def __init__(self, name: str, namespace: str):
        super().__init__(name)
        self.namespace = namespace
        self.ctx: RobotContext | None = None

    def setup(self, **kwargs) -> None:
        client = self.attach_blackboard_client(name=self.name, namespace=self.namespace)
        client.register_key(key=CONTEXT_KEY, access=Access.READ)
        self.ctx = client.get(CONTEXT_KEY)


def robot_too_close(obs: Observation, limit: float) -> bool:
    """Whether the nearest robot seen (robot_xy is nearest first) is closer than ``limit``."""
    xy = obs.robot_xy
    return bool(xy) and math.hypot(xy[0] - obs.x, xy[1] - obs.y) < limit


def robot_ahead(obs: Observation, limit: float) -> tuple[float, float] | None:
    """The nearest robot closer than ``limit`` in front of the robot (its half-plane ahead), if any."""
    xy = obs.robot_xy
    cos_t, sin_t = math.cos(obs.theta), math.sin(obs.theta)
    for i in range(0, len(xy), 2):
        dx, dy = xy[i] - obs.x, xy[i + 1] - obs.y
        if math.hypot(dx, dy) >= limit:
            return None  # nearest first: every later one is farther
        if dx * cos_t + dy * sin_t > 0.0:
            return xy[i], xy[i + 1]
    return None


class Avoid(RobotBehaviour):
    """Sidestep the nearest robot ahead closer than ``avoid_distance``.

    Only robots ahead count: a robot behind is its own business, so a carrier
    is never pushed back by a follower. The sidestep is a right angle to the
    line towards the other robot, on the side away from it (to the right when
    dead ahead), and the side that leads away from a wall when the other one
    would run into it: a wall stops a robot without turning it. After
    ``avoid_patience`` steps of sidestepping in a row, robots ahead are
    ignored for as long (robots do not block each other physically), which
    bounds the time any task can be held up: no livelock.
    """

    def update(self) -> Status:
        ctx = self.ctx
        cfg, obs = ctx.config, ctx.obs
        if ctx.avoid_rest > 0:
            ctx.avoid_rest -= 1
            return Status.FAILURE
        other = robot_ahead(obs, cfg.avoid_distance)
        if other is None:
            ctx.avoid_run = 0
            return Status.FAILURE
        ctx.avoid_run += 1
        if ctx.avoid_run > cfg.avoid_patience:
            ctx.avoid_run = 0
            ctx.avoid_rest = cfg.avoid_patience
            return Status.FAILURE
        dx, dy = other[0] - obs.x, other[1] - obs.y
        # Other one on the left of the heading (or dead ahead): step right, else left.
        side = -1.0 if math.cos(obs.theta) * dy - math.sin(obs.theta) * dx >= 0.0 else 1.0
        tx, ty = self._aside(obs.x, obs.y, dx, dy, side)
        if not self._inside(tx, ty):
            tx, ty = self._aside(obs.x, obs.y, dx, dy, -side)
        ctx.steer_to(tx, ty)
        return Status.RUNNING

    @staticmethod
    def _aside(x: float, y: float, dx: float, dy: float, side: float) -> tuple[float, float]:
        """A point one metre away at a right angle to (dx, dy): side +1 to its left, -1 to its right."""
        norm = math.hypot(dx, dy) or 1.0
        return x - side * dy / norm, y + side * dx / norm

    def _inside(self, x: float, y: float) -> bool:
        arena = self.ctx.arena
        return 0.0 <= x <= arena.width and 0.0 <= y <= arena.height


class Sense(RobotBehaviour):
    """The condition of a colour's subtree: carrying that colour, or free and seeing it."""

    def __init__(self, name: str, namespace: str, colour: int):
        super().__init__(name, namespace)
        self.colour = colour

    def update(self) -> Status:
        obs = self.ctx.obs
        if obs.carrying_colour == self.colour or (obs.carrying == NO_TARGET and self.colour in obs.target_colours):
            self.ctx.sensed.add(self.colour)
            return Status.SUCCESS
        return Status.FAILURE


class Deliver(RobotBehaviour):
    """Carry a target of ``colour`` to (x, y) and drop it there."""

    def __init__(self, name: str, namespace: str, colour: int, x: float, y: float, radius: float):
        super().__init__(name, namespace)
        self.colour, self.x, self.y, self.radius = colour, x, y, radius

    def update(self) -> Status:
        ctx = self.ctx
        if ctx.obs.carrying_colour != self.colour:
            return Status.FAILURE
        if ctx.steer_to(self.x, self.y) <= self.radius:
            ctx.linear = ctx.angular = 0.0
            ctx.action = ACTION_DROP
            return Status.SUCCESS
        return Status.RUNNING


class Fetch(RobotBehaviour):
    """Go to the nearest visible free target of ``colour`` and pick it up."""

    def __init__(self, name: str, namespace: str, colour: int, reach: float):
        super().__init__(name, namespace)
        self.colour, self.reach = colour, reach

    def update(self) -> Status:
        ctx = self.ctx
        obs = ctx.obs
        if obs.carrying != NO_TARGET:
            return Status.FAILURE
        colours = obs.target_colours
        try:
            i = colours.index(self.colour)  # targets are nearest first
        except ValueError:
            return Status.FAILURE
        tx, ty = obs.target_xy[2 * i], obs.target_xy[2 * i + 1]
        if ctx.steer_to(tx, ty) <= self.reach:
            ctx.linear = ctx.angular = 0.0
            ctx.action = ACTION_PICK
            ctx.target_id = obs.target_ids[i]
        return Status.RUNNING


class Ask(RobotBehaviour):
    """Note every visible colour the robot has no subtree for; the brain turns them into queries."""

    def update(self) -> Status:
        ctx = self.ctx
        for colour in ctx.obs.target_colours:
            if colour not in ctx.known and colour not in ctx.asked:
                ctx.asked.append(colour)
        return Status.FAILURE


class Walk(RobotBehaviour):
    """Random walk: a new random turn rate every ``walk_turn_period`` steps, away from walls."""

    def initialise(self) -> None:
        self.ctx.walk_countdown = 0

    def update(self) -> Status:
        ctx = self.ctx
        cfg, obs, arena = ctx.config, ctx.obs, ctx.arena
        margin = cfg.wall_margin
        if not (margin <= obs.x <= arena.width - margin and margin <= obs.y <= arena.height - margin):
            ctx.steer_to(arena.width / 2.0, arena.height / 2.0)
            ctx.walk_countdown = 0
            return Status.RUNNING
        if ctx.walk_countdown <= 0:
            ctx.walk_turn = ctx.rng.uniform(-cfg.max_turn, cfg.max_turn) / 2.0
            ctx.walk_countdown = cfg.walk_turn_period
        ctx.walk_countdown -= 1
        ctx.linear = cfg.cruise_speed
        ctx.angular = ctx.walk_turn
        return Status.RUNNING
