"""Ticks whose outcome is known before they run: tick only what can change.

A robot spends most steps in one of two steady states (study trials, 50
robots: about 80 % walking, 13-17 % carrying a target to its zone), both
with nobody too close and no rest from avoidance:

* **walking**: free, and no target in sight of a colour it knows (none at all,
  or only colours it has no subtree for). Every condition of the tree fails
  (ask, avoid, each handler: a knowledge subtree is ``seq(sense(c), ...)``
  of one colour c, ephem_agent.subtree.handled_colour) and walk keeps running.
* **carrying** colour c towards c's zone, not arrived yet, and every handler
  of the canonical shape ``seq(sense, sel(deliver, fetch))`` that robots
  build and share (:func:`ephem_agent.subtree.colour_handler`). Ask and
  avoid fail, the handlers before c's fail at their sense, c's sense
  succeeds and its deliver keeps running.

When the previous tick ended in the same state (same carried colour, tree
unchanged), a full tick leaves every status and ``current_child`` exactly as
they are: a memory-less composite ticked with the same child results
repeats itself, and the only hooks such a tick calls are py_trees' empty
ones (tests/agent/test_fast_tick.py drives long runs of both states against
py_trees' own tick). What remains of the tick are the behaviours' effects on
the robot's context, which :meth:`SteadyTicks.replay` applies in the tick's
order: ask's update (it notes unknown colours in sight), avoid's reset of its
run, then walk's update (walking), or the sense's note and deliver's update
(carrying). Whether deliver arrives is decided beforehand with deliver's own
distance expression; an arriving robot gets a full tick.
"""

from __future__ import annotations

import math

import py_trees
from py_trees.composites import Selector, Sequence

from ephem_agent.behaviours import Ask, Deliver, Fetch, Sense, Walk, robot_too_close
from ephem_agent.context import RobotContext
from ephem_core.messages import NO_TARGET, Observation

WALKING = -1  # the walking state; a carrying state is the carried colour (0..3)


def deliverer(handler: py_trees.behaviour.Behaviour, colour: int) -> Deliver | None:
    """The deliver leaf of a handler of the canonical shape for ``colour``, else None."""
    if type(handler) is not Sequence or len(handler.children) != 2:
        return None
    sense, choice = handler.children
    if type(sense) is not Sense or sense.colour != colour or type(choice) is not Selector:
        return None
    if len(choice.children) != 2:
        return None
    deliver, fetch = choice.children
    if type(deliver) is not Deliver or deliver.colour != colour or type(fetch) is not Fetch:
        return None
    return deliver


class SteadyTicks:
    """One brain's steady states: which one the last tick ended in, and the replay of the next."""

    def __init__(self, ask: Ask, walk: Walk, avoid_distance: float):
        self.ask = ask
        self.walk = walk
        self.avoid_distance = avoid_distance
        self.last: int | None = None  # WALKING, a carried colour, or None (no steady state)
        # Each handler's deliver leaf by colour; none at all when a handler is not of the canonical shape
        # (then no carrying state is steady).
        self.deliverers: dict[int, Deliver] = {}

    def tree_changed(self, handlers: dict[int, py_trees.behaviour.Behaviour]) -> None:
        """After a graft or a prune: the next tick is a full one."""
        self.last = None
        found = {colour: deliverer(handler, colour) for colour, handler in handlers.items()}
        canonical = all(d is not None for d in found.values())
        self.deliverers = {c: d for c, d in found.items() if d is not None} if canonical else {}

    def advance(self, obs: Observation, ctx: RobotContext, replay: bool = True) -> bool:
        """Note the steady state this step's tick ends in; replay the tick if it can be (``replay``).

        True when the tick was replayed; False when the caller must tick the tree.
        """
        state = self.state(obs, ctx)
        replayed = replay and self.replay(state, obs, ctx)
        self.last = state
        return replayed

    def state(self, obs: Observation, ctx: RobotContext) -> int | None:
        """The steady state this step's tick will end in, or None if it is none of them."""
        if ctx.avoid_rest != 0 or (obs.robot_xy and robot_too_close(obs, self.avoid_distance)):
            return None
        if obs.carrying == NO_TARGET:
            return WALKING if ctx.known.isdisjoint(obs.target_colours) else None
        colour = obs.carrying_colour
        deliver = self.deliverers.get(colour)
        # Deliver.update's own test (ctx.steer_to's distance), without its effects.
        if deliver is None or math.hypot(deliver.x - obs.x, deliver.y - obs.y) <= deliver.radius:
            return None
        return colour

    def replay(self, state: int | None, obs: Observation, ctx: RobotContext) -> bool:
        """Apply the effects of a tick from ``state`` into ``state`` again; False when a full tick is due."""
        if state is None or state != self.last:
            return False
        if obs.target_colours:
            self.ask.update()  # notes the unknown colours in sight (with none in sight it does nothing)
        ctx.avoid_run = 0  # Avoid.update with nobody ahead
        if state == WALKING:
            self.walk.update()
            return True
        ctx.sensed.add(state)  # Sense.update of the carried colour
        self.deliverers[state].update()  # RUNNING: not arrived (state())
        return True
