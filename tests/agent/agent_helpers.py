"""Builders for hand-made observations, brains and a lockstep message bus.

Everything goes through the public brain API only: ``Brain.step(obs, inbox)``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable

from ephem_core.arena import ArenaGeometry
from ephem_agent.brain import Brain
from ephem_agent.codec import serialize
from ephem_core.config.brain import OPEN_WINDOW_MODEL, BrainConfig
from ephem_core.messages import (
    NO_COLOUR,
    NO_TARGET,
    KnowledgeMessage,
    KnowledgeQuery,
    KnowledgeResponse,
    Observation,
)
from ephem_agent.subtree import colour_handler

ARENA = ArenaGeometry(width=20.0, height=20.0, zone_size=2.0)
REACH = 0.3
# The scenarios of these tests were written for ephem's open-window model (OPEN_WINDOW_MODEL: answers
# from any knower, no wait, forgetting by subtree age, sensing in view, smooth motion), a 5 m radio
# and a 1 m/s robot; tests of the reference model's rules build their own configs (REFERENCE).
CONFIG = BrainConfig(**{**OPEN_WINDOW_MODEL, "comm_range": 5.0, "cruise_speed": 1.0, "walk_turn_period": 100})
REFERENCE = BrainConfig(comm_range=5.0)


def config(**changes) -> BrainConfig:
    return dataclasses.replace(CONFIG, **changes)


def make_brain(name: str, kind: str, cfg: BrainConfig | None = None, seed: int = 1, reach: float = REACH) -> Brain:
    return Brain(name, kind, cfg or CONFIG, ARENA, seed, reach)


def observe(
    step: int,
    x: float = 10.0,
    y: float = 10.0,
    theta: float = 0.0,
    *,
    targets: Iterable[tuple[int, int, float, float]] = (),
    robots: Iterable[tuple[float, float]] = (),
    carrying: int = NO_TARGET,
    carrying_colour: int = NO_COLOUR,
    expected: int = 0,
) -> Observation:
    """An observation; ``targets`` are (id, colour, x, y), nearest first."""
    targets = list(targets)
    return Observation(
        step=step,
        knowledge_expected=expected,
        x=x,
        y=y,
        theta=theta,
        carrying=carrying,
        carrying_colour=carrying_colour,
        target_ids=[t[0] for t in targets],
        target_colours=[t[1] for t in targets],
        target_xy=[v for t in targets for v in (t[2], t[3])],
        robot_xy=[v for r in robots for v in r],
    )


def handler_string(colour: int, reach: float = REACH, radius: float | None = None) -> str:
    """The canonical string an innate robot of this arena holds for ``colour``."""
    zx, zy = ARENA.zone_centre(colour)
    return serialize(colour_handler(colour, zx, zy, CONFIG.deliver_radius if radius is None else radius, reach))


def response_to(query: KnowledgeQuery, subtree: str, responder: str = "robot_99", seq: int = 1,
                x: float | None = None, y: float | None = None, step: int | None = None) -> KnowledgeResponse:
    return KnowledgeResponse(
        step=query.step + 1 if step is None else step,
        seq=seq,
        query_id=query.query_id,
        responder=responder,
        asker=query.asker,
        x=query.x if x is None else x,
        y=query.y if y is None else y,
        colour=query.colour,
        subtree=subtree,
    )


def teach(brain: Brain, colour: int, step: int, subtree: str | None = None, **obs_kwargs):
    """Make ``brain`` ask for ``colour`` at ``step`` and answer it at ``step + 1``.

    Returns the states of the answering step. The robot sees one target of
    ``colour`` at the ask step and nothing at the graft step.
    """
    x, y = obs_kwargs.pop("x", 10.0), obs_kwargs.pop("y", 10.0)
    _, outbox, _ = brain.step(observe(step, x, y, targets=[(900 + colour, colour, x + 3.0, y)], **obs_kwargs), [])
    queries = [m for m in outbox if isinstance(m, KnowledgeQuery) and m.colour == colour]
    assert len(queries) == 1, f"{brain.name} did not ask for colour {colour} at step {step}: {outbox}"
    response = response_to(queries[0], handler_string(colour) if subtree is None else subtree)
    _, _, states = brain.step(observe(step + 1, x, y, **obs_kwargs), [response])
    return states


class Bus:
    """The lockstep bus: what a robot sends at step k is everyone's inbox at step k+1.

    Range is not applied here; the brains apply it themselves, as they must.
    """

    def __init__(self, brains: list[Brain]):
        self.brains = brains
        self.pending: list[KnowledgeMessage] = []
        self.sent: list[KnowledgeMessage] = []
        self.states: dict[str, list] = {b.name: [] for b in brains}
        self.commands: dict[str, list] = {b.name: [] for b in brains}

    def step(self, k: int, observations: Callable[[Brain, int], Observation]) -> list[KnowledgeMessage]:
        inbox = self.pending
        outgoing: list[KnowledgeMessage] = []
        for brain in self.brains:
            command, outbox, states = brain.step(observations(brain, k), list(inbox))
            assert command.knowledge_sent == len(outbox)
            outgoing.extend(outbox)
            self.states[brain.name].extend(states)
            self.commands[brain.name].append(command)
        self.pending = outgoing
        self.sent.extend(outgoing)
        return outgoing
