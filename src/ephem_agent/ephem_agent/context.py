"""The context one robot's behaviours act on: its observation in, its command out, and how it steers.

It lives on the py_trees blackboard under the robot's namespace
(``/robot_<i>/context``); the brain writes the observation and what it
decided besides (the pause, the latched target) before each tick.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

from ephem_core.arena import ArenaGeometry
from ephem_core.config.brain import BrainConfig
from ephem_core.messages import ACTION_NONE, NO_COLOUR, NO_TARGET, Observation

__all__ = ["CONTEXT_KEY", "TURN_IN_PLACE", "RobotContext", "no_observation", "wrap"]

CONTEXT_KEY = "context"
# KTBT section 6, "Motion": the robot turns in place while its heading error is at least this.
TURN_IN_PLACE = math.radians(5.0)


def no_observation() -> Observation:
    """What a context holds before its robot's first step: step -1, at the origin, carrying and seeing nothing.

    Behaviours tick only inside ``Brain.step``, which puts the step's
    observation in the context first; before that, only the brain looks, at
    what the robot carries (nothing, as here).
    """
    return Observation(step=-1, knowledge_expected=0, x=0.0, y=0.0, theta=0.0)


@dataclass(slots=True)
class RobotContext:
    """Everything the behaviours of one robot read and write during a tick."""

    name: str
    config: BrainConfig
    arena: ArenaGeometry
    rng: random.Random
    known: set[int] = field(default_factory=set)  # colours with a subtree (innate or learned)
    # The observation of the step being ticked (no_observation() before the brain's first step).
    obs: Observation = field(default_factory=no_observation)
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
    # Sensing on_entry: the target latched when it entered range (the brain sets both before a tick).
    latched: int = NO_TARGET
    latched_colour: int = NO_COLOUR
    waiting: bool = False  # the brain's pause: Hold stands still
    walked: bool = False  # this tick ran the random walk (idle forgetting counts these ticks)
    # Motion reference: the walk's heading (None: not aimed yet, standing still).
    walk_heading: float | None = None
    walk_started: bool = False

    def reset_command(self) -> None:
        self.linear = 0.0
        self.angular = 0.0
        self.action = ACTION_NONE
        self.target_id = NO_TARGET
        self.asked.clear()
        self.sensed.clear()
        self.walked = False

    def steer_heading(self, heading: float) -> None:
        """Motion reference: turn in place towards ``heading`` until within 5 degrees, then drive.

        The reference sets the body's velocity along the desired direction
        once the error is below 5 degrees; on a unicycle that is the turn that
        closes the error within the step, at full speed.
        """
        cfg = self.config
        error = wrap(heading - self.obs.theta)
        limit = cfg.max_turn
        self.angular = max(-limit, min(limit, error / cfg.dt))
        self.linear = 0.0 if abs(error) >= TURN_IN_PLACE else cfg.cruise_speed

    def steer_to(self, tx: float, ty: float, speed: float | None = None) -> float:
        """Point the command at (tx, ty); returns the distance to it."""
        obs = self.obs
        dx, dy = tx - obs.x, ty - obs.y
        if self.config.motion == "reference":
            self.steer_heading(math.atan2(dy, dx))
            return math.hypot(dx, dy)
        error = wrap(math.atan2(dy, dx) - obs.theta)
        # Turn within one step at most; drive only when roughly facing the goal.
        dt_turn = self.config.max_turn
        self.angular = max(-dt_turn, min(dt_turn, error * 100.0))
        cruise = self.config.cruise_speed if speed is None else speed
        self.linear = cruise * max(0.0, math.cos(error))
        return math.hypot(dx, dy)


def wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
