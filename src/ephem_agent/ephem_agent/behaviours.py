"""The robot's py_trees behaviours and the context they act on.

Every behaviour reads the robot's :class:`RobotContext` (observation in,
command out). The context lives on the py_trees blackboard under the
robot's namespace (``/robot_<i>/context``), so many robots can share one
process; each behaviour resolves it once, when it is built, and keeps the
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
Hold (in trees with a wait, ``brain.wait_iterations`` > 0) stands still while
the robot waits: RUNNING then, else FAILURE.

``brain.sensing`` and ``brain.motion`` choose between two readings of the same
behaviours (KTBT-MECHANISMS.md sections 2 and 6 for ``on_entry`` and
``reference``):

- sensing ``on_entry``: Sense, Fetch and Ask look at the one target the robot
  latched when it entered range (``RobotContext.latched``, set by the brain),
  and Fetch picks it at once; ``in_view``: at every target in range, and Fetch
  drives to the nearest.
- motion ``reference``: steering turns in place while the heading error is at
  least 5 degrees, else drives straight at full speed; Walk re-aims every
  1-5 s at a random far point; Avoid deflects 70-79 degrees left of the sum of
  the repulsions of robots and walls in its collision sphere; Deliver heads
  for the zone centre with a -4..+5 degree jitter and drops once within
  ``deliver_radius`` per axis. ``smooth``: ephem's earlier proportional
  steering, turn-rate walk and sidestep.
"""

from __future__ import annotations

import math

import py_trees
from py_trees.common import Access, Status

from ephem_agent.context import CONTEXT_KEY, RobotContext, wrap as _wrap
from ephem_agent.repulsion import repulsion
from ephem_core.messages import ACTION_DROP, ACTION_PICK, NO_COLOUR, NO_TARGET, Observation

# KTBT section 6, "Random walk": re-aim every U[1, 5) s (the first interval U[0, 5), standing still),
# at an integer point of [-10000, 9999]^2 u about the arena centre (1 u = 1 cm).
WALK_INTERVAL_S = (1.0, 5.0)
WALK_AIM_U = (-10000, 9999)
AVOID_TURN_DEG = (70, 79)  # KTBT section 6, "Collision avoidance": a random integer each tick
DELIVER_JITTER_DEG = (-4, 5)  # KTBT section 6, "Walk to zone": a random integer each tick


class RobotBehaviour(py_trees.behaviour.Behaviour):
    """A behaviour that acts on its robot's context, found on the blackboard."""

    def __init__(self, name: str, namespace: str):
        super().__init__(name)
        self.namespace = namespace
        client = self.attach_blackboard_client(name=name, namespace=namespace)
        client.register_key(key=CONTEXT_KEY, access=Access.READ)
        # The brain puts the context on the blackboard before it builds any behaviour of the robot.
        self.ctx: RobotContext = client.get(CONTEXT_KEY)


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
        if ctx.config.motion == "reference":
            return self._deflect()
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

    def _deflect(self) -> Status:
        """Motion reference: head 70-79 degrees left of the summed repulsion; the walk keeps that heading."""
        ctx = self.ctx
        push = repulsion(ctx.obs, ctx.config.avoid_distance, ctx.config.wall_avoid_distance, ctx.arena)
        if push is None:
            return Status.FAILURE
        heading = math.atan2(push[1], push[0]) + math.radians(ctx.rng.randint(*AVOID_TURN_DEG))
        ctx.walk_heading = heading
        ctx.steer_heading(heading)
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
        ctx = self.ctx
        obs = ctx.obs
        if ctx.config.sensing == "on_entry":
            seen = ctx.latched_colour == self.colour
        else:
            seen = self.colour in obs.target_colours
        if obs.carrying_colour == self.colour or (obs.carrying == NO_TARGET and seen):
            ctx.sensed.add(self.colour)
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
        if ctx.config.motion == "reference":
            return self._to_zone()
        if ctx.steer_to(self.x, self.y) <= self.radius:
            ctx.linear = ctx.angular = 0.0
            ctx.action = ACTION_DROP
            return Status.SUCCESS
        return Status.RUNNING


    def _to_zone(self) -> Status:
        """Motion reference: drop once within ``radius`` of the centre per axis, else head there with jitter."""
        ctx = self.ctx
        dx, dy = self.x - ctx.obs.x, self.y - ctx.obs.y
        if max(abs(dx), abs(dy)) <= self.radius:
            ctx.linear = ctx.angular = 0.0
            ctx.action = ACTION_DROP
            return Status.SUCCESS
        ctx.steer_heading(math.atan2(dy, dx) + math.radians(ctx.rng.randint(*DELIVER_JITTER_DEG)))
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
        if ctx.config.sensing == "on_entry":
            return self._pick_latched()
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


    def _pick_latched(self) -> Status:
        """Sensing on_entry: the latched target, at once when within reach (KTBT section 6, "Pick-up")."""
        ctx = self.ctx
        if ctx.latched_colour != self.colour:
            return Status.FAILURE
        obs = ctx.obs
        i = obs.target_ids.index(ctx.latched)
        if ctx.steer_to(obs.target_xy[2 * i], obs.target_xy[2 * i + 1]) <= self.reach:
            ctx.linear = ctx.angular = 0.0
            ctx.action = ACTION_PICK
            ctx.target_id = ctx.latched
        return Status.RUNNING


class Ask(RobotBehaviour):
    """Note every visible colour the robot has no subtree for; the brain turns them into queries.

    Sensing on_entry: the colour of the latched target only, when the robot carries nothing.
    """

    def update(self) -> Status:
        ctx = self.ctx
        if ctx.config.sensing == "on_entry":
            colour = ctx.latched_colour
            if colour != NO_COLOUR and colour not in ctx.known and ctx.obs.carrying == NO_TARGET:
                ctx.asked.append(colour)
            return Status.FAILURE
        for colour in ctx.obs.target_colours:
            if colour not in ctx.known and colour not in ctx.asked:
                ctx.asked.append(colour)
        return Status.FAILURE


class Hold(RobotBehaviour):
    """Stand still while the robot waits (KTBT section 2, "Window": StopWalk turns towards +x)."""

    def update(self) -> Status:
        ctx = self.ctx
        if not ctx.waiting:
            return Status.FAILURE
        cfg = ctx.config
        error = _wrap(0.0 - ctx.obs.theta)
        ctx.linear = 0.0
        ctx.angular = max(-cfg.max_turn, min(cfg.max_turn, error / cfg.dt))
        return Status.RUNNING


class Walk(RobotBehaviour):
    """Random walk: motion reference re-aims every 1-5 s; smooth draws a turn rate every walk_turn_period steps.

    With motion reference the timer advances only on ticks that walk, so it
    survives other branches (KTBT section 6, "Random walk").
    """

    def initialise(self) -> None:
        if self.ctx.config.motion != "reference":
            self.ctx.walk_countdown = 0

    def update(self) -> Status:
        ctx = self.ctx
        ctx.walked = True
        if ctx.config.motion == "reference":
            return self._reference_walk()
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

    def _reference_walk(self) -> Status:
        ctx = self.ctx
        cfg, obs = ctx.config, ctx.obs
        if ctx.walk_countdown <= 0:
            if ctx.walk_heading is None and not ctx.walk_started:  # the first interval: stand still
                ctx.walk_started = True
                ctx.walk_countdown = max(1, round(ctx.rng.uniform(0.0, WALK_INTERVAL_S[1]) / cfg.dt))
            else:
                cx, cy = ctx.arena.centre
                px = cx + ctx.rng.randint(*WALK_AIM_U) / 100.0
                py = cy + ctx.rng.randint(*WALK_AIM_U) / 100.0
                ctx.walk_heading = math.atan2(py - obs.y, px - obs.x)
                ctx.walk_countdown = max(1, round(ctx.rng.uniform(*WALK_INTERVAL_S) / cfg.dt))
        ctx.walk_countdown -= 1
        if ctx.walk_heading is None:
            ctx.linear = ctx.angular = 0.0
        else:
            ctx.steer_heading(ctx.walk_heading)
        return Status.RUNNING
