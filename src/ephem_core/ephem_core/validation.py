"""Checks of what comes off the wire, before it reaches a brain or the world core.

Transport-independent: each function takes the core's dataclasses (or plain
values) and returns ``""`` when the input is acceptable, or the reason to
refuse it. The ROS shell (agent node, world node, recorder), or whatever
transport carries observations, commands and knowledge, calls them and
counts each refusal by its reason (docs/robustness.md, threat model).

Bounds: a robot sends at most ``QUERIES_PER_STEP`` queries and one response
per query it heard in a step, so its messages of one step number at most
``QUERIES_PER_STEP * robots`` (this is also the largest ``knowledge_sent``
a command may claim); lockstep steps are accepted only inside the window
the protocol allows (``knowledge_window``, ``observation_window``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

from ephem_core.messages import (
    ACTION_DROP,
    ACTION_NONE,
    ACTION_PICK,
    COLOURS,
    NO_COLOUR,
    Command,
    KnowledgeMessage,
    KnowledgeResponse,
    Observation,
    sender_of,
)

QUERIES_PER_STEP = 4  # one query per colour and step
MAX_NAME = 64  # characters in a robot's name on the wire
MAX_SUBTREE = 4096  # characters of a subtree string (the codec's MAX_LENGTH; checked by a test)
MAX_SPEED = 1e3  # m/s or rad/s: beyond any robot (the world clamps to its own max_speed)
_COLOURS = frozenset(COLOURS)
_CARRIED = _COLOURS | {NO_COLOUR}  # a carried target's colour, or none
_ACTIONS = frozenset((ACTION_NONE, ACTION_PICK, ACTION_DROP))


def max_messages_per_step(robots: int) -> int:
    """The most knowledge messages one robot can send in one step."""
    return QUERIES_PER_STEP * robots


def _finite(values: Sequence[float]) -> bool:
    return all(map(math.isfinite, values))  # map, not a generator: no Python frame per value


def observation_problem(obs: Observation, robots: int, knowledge_sent: Sequence[int] | None = None) -> str:
    """Why an observation cannot be the world's for a trial of ``robots`` robots ("" if it can)."""
    if not _finite((obs.x, obs.y, obs.theta)):
        return "observation: pose not finite"
    targets = len(obs.target_ids)
    if len(obs.target_colours) != targets or len(obs.target_xy) != 2 * targets:
        return (f"observation: {targets} target ids, {len(obs.target_colours)} colours and "
                f"{len(obs.target_xy)} coordinates do not match")
    if len(obs.robot_xy) % 2 or len(obs.robot_xy) > 2 * max(0, robots - 1):
        return f"observation: robot_xy of {len(obs.robot_xy)} values for {robots} robots"
    if not _finite(obs.target_xy) or not _finite(obs.robot_xy):
        return "observation: coordinates not finite"
    if any(c not in COLOURS for c in obs.target_colours):
        return "observation: target colour out of range"
    if obs.carrying_colour not in COLOURS and obs.carrying_colour != NO_COLOUR:
        return "observation: carried colour out of range"
    if (obs.carrying < 0) != (obs.carrying_colour == NO_COLOUR):
        return "observation: carried target and its colour disagree"
    if knowledge_sent is not None:
        if len(knowledge_sent) != robots:
            return f"observation: knowledge_sent of {len(knowledge_sent)} robots, not {robots}"
        bound = max_messages_per_step(robots)
        # min/max run in C: every robot checks the whole swarm's list each step (N^2 per step)
        if knowledge_sent and not (min(knowledge_sent) >= 0 and max(knowledge_sent) <= bound):
            return f"observation: a robot's knowledge_sent outside 0..{bound}"
        if obs.knowledge_expected != sum(knowledge_sent):
            return "observation: knowledge_expected is not the sum of knowledge_sent"
    return ""


def observations_clean(observations: Sequence[Observation], robots: int) -> bool:
    """True when :func:`observation_problem` finds nothing in any of ``observations`` (each with its own
    ``knowledge_sent``): the same checks, made once over a batch's observations instead of once per robot.

    An agents process checks its robots' observations of a step with this;
    only when it is False does each robot run :func:`observation_problem`
    itself (and refuse by its reason, as before). One shared
    ``knowledge_sent`` list, as a batch's observations have, is checked once.
    """
    return not observations or (_sensed_clean(observations, robots) and _knowledge_sent_clean(observations, robots))


def _sensed_clean(observations: Sequence[Observation], robots: int) -> bool:
    """What the world sensed for each robot: its pose, the targets and robots it sees, what it carries."""
    chain = itertools.chain.from_iterable
    if not (_finite([o.x for o in observations]) and _finite([o.y for o in observations])
            and _finite([o.theta for o in observations])):
        return False
    robot_values = 2 * max(0, robots - 1)
    for o in observations:
        targets = len(o.target_ids)
        if (len(o.target_colours) != targets or len(o.target_xy) != 2 * targets
                or len(o.robot_xy) % 2 or len(o.robot_xy) > robot_values):
            return False
        if (o.carrying < 0) != (o.carrying_colour == NO_COLOUR):
            return False
    if not _finite(list(chain(o.target_xy for o in observations))) or not _finite(
            list(chain(o.robot_xy for o in observations))):
        return False
    if not set(chain(o.target_colours for o in observations)) <= _COLOURS:
        return False
    return {o.carrying_colour for o in observations} <= _CARRIED


def _knowledge_sent_clean(observations: Sequence[Observation], robots: int) -> bool:
    """Each observation's ``knowledge_sent`` in bounds and summing to its ``knowledge_expected``; a list
    shared by several observations (a batch's) is checked once."""
    sums: dict[int, int] = {}  # id of a knowledge_sent list already checked -> its sum
    for o in observations:
        sent = o.knowledge_sent
        if sent is None:
            continue
        total = sums.get(id(sent))
        if total is None:
            bound = max_messages_per_step(robots)
            if len(sent) != robots or (sent and not (min(sent) >= 0 and max(sent) <= bound)):
                return False
            total = sums[id(sent)] = sum(sent)
        if o.knowledge_expected != total:
            return False
    return True


def observation_window(step: int, last_step: int, clock_step: int) -> str:
    """Refuse an observation step outside the lockstep window.

    ``last_step`` is the robot's last step done or pending (-1: none yet,
    e.g. after a restart), ``clock_step`` the world's newest ``/clock`` step
    (-1: no clock, as for the batch transport's hosted robots). A step is
    accepted if it is after the last one and at most one ahead of ``/clock``
    (an observation may overtake its step's ``/clock``); without a clock, at
    most one after the last step (any step for the first).
    """
    if step <= last_step:
        return "observation: a step already done"
    if clock_step < 0:
        if last_step >= 0 and step > last_step + 1:
            return "observation: stamped ahead of the lockstep"
        return ""
    if step > max(clock_step, last_step) + 1:
        return "observation: stamped ahead of the world's clock"
    return ""


def knowledge_window(step: int, collecting: int) -> str:
    """Refuse a knowledge message outside the window a robot collecting step ``collecting``'s inbox accepts.

    The inbox of step k holds messages stamped k - 1; robots one step ahead
    already send messages stamped k (for step k + 1). Nothing else is
    anybody's in lockstep (``collecting`` < 0: not started, anything goes).
    """
    if collecting >= 0 and not collecting - 1 <= step <= collecting:
        return "transport: message stamped outside the current steps"
    return ""


def knowledge_problem(message: KnowledgeMessage, robots: set[str] | frozenset[str], n_robots: int) -> str:
    """Why a knowledge message cannot be a robot's of this trial ("" if it can); the window is separate."""
    sender = sender_of(message)
    if len(sender) > MAX_NAME or sender not in robots:
        return "transport: sender is not a robot of this trial"
    if not 1 <= message.seq <= max_messages_per_step(n_robots):
        return "transport: sequence number out of range"
    if message.colour not in COLOURS:
        return "transport: colour out of range"
    if not _finite((message.x, message.y)):
        return "transport: position not finite"
    if isinstance(message, KnowledgeResponse):
        if len(message.asker) > MAX_NAME or message.asker not in robots:
            return "transport: asker is not a robot of this trial"
        if len(message.subtree) > MAX_SUBTREE:
            return "transport: subtree string longer than the codec's limit"
    return ""


def command_problem(command: Command, step: int, robots: int) -> str:
    """Why a command cannot be a robot's answer to step ``step`` ("" if it can)."""
    if command.step != step:
        return "command: not for the current step"
    if not _finite((command.linear, command.angular)) or max(abs(command.linear), abs(command.angular)) > MAX_SPEED:
        return "command: velocity not finite or beyond any robot"
    if command.action not in (ACTION_NONE, ACTION_PICK, ACTION_DROP):
        return "command: unknown action"
    if not 0 <= command.knowledge_sent <= max_messages_per_step(robots):
        return f"command: knowledge_sent outside 0..{max_messages_per_step(robots)}"
    return ""


def commands_clean(commands: Sequence[Command], step: int, robots: int) -> bool:
    """True when :func:`command_problem` finds nothing in any of ``commands``: one check for a batch.

    The world checks an agents process's batch with this; only when it is
    False is each command checked (and refused by its reason) on its own.
    """
    if not commands:
        return True
    bound = max_messages_per_step(robots)
    linear = [c.linear for c in commands]
    angular = [c.angular for c in commands]
    sent = [c.knowledge_sent for c in commands]
    return ({c.step for c in commands} == {step} and _finite(linear) and _finite(angular)
            and max(map(abs, linear)) <= MAX_SPEED and max(map(abs, angular)) <= MAX_SPEED
            and {c.action for c in commands} <= _ACTIONS and min(sent) >= 0 and max(sent) <= bound)
