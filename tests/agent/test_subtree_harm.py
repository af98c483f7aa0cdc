"""Harmful but well-formed subtrees are refused before grafting (issue 15, item 12)."""

from __future__ import annotations

import pytest

from ephem_agent.codec import parse, serialize
from ephem_agent.subtree import colour_handler, harm
from ephem_core.arena import ArenaGeometry
from ephem_core.messages import COLOURS

ARENA = ArenaGeometry(10.0, 10.0, 2.0)


def test_every_innate_subtree_is_harmless():
    for colour in COLOURS:
        x, y = ARENA.zone_centre(colour)
        assert harm(parse(serialize(colour_handler(colour, x, y, 0.75, 0.25))), colour, ARENA) == ""


@pytest.mark.parametrize(("text", "why"), [
    ("ephem/1 seq(sense(colour=R))", "cannot make progress"),
    ("ephem/1 seq(sense(colour=R),fetch(colour=R,reach=0.25))", "cannot make progress"),
    ("ephem/1 seq(sense(colour=R),sel(deliver(colour=R,radius=0.75,x=10000,y=10000),"
     "fetch(colour=R,reach=0.25)))", "outside the R zone"),
    ("ephem/1 seq(sense(colour=R),sel(deliver(colour=R,radius=0.75,x=9,y=9),"  # the Y zone
     "fetch(colour=R,reach=0.25)))", "outside the R zone"),
])
def test_harmful_subtrees_are_named(text, why):
    assert why in harm(parse(text), 0, ARENA)


def test_the_brain_refuses_a_harmful_answer_and_keeps_asking():
    """A forged answer that freezes (bare sense) or sends away (far deliver point) is rejected, not grafted."""
    from ephem_agent.brain import Brain
    from ephem_core.config import load_experiment
    from ephem_core.messages import KnowledgeResponse, Observation

    from tests.robustness.helpers import THREE

    spec = load_experiment(THREE).spec("in_range", 0)
    brain = Brain("robot_0", "I", spec.brain, spec.arena, 1)
    obs = Observation(step=0, knowledge_expected=0, x=1.0, y=1.0, theta=0.0, target_ids=[7], target_colours=[0],
                      target_xy=[1.5, 1.5])
    _, outbox, _ = brain.step(obs, [])
    query = next(m for m in outbox if getattr(m, "asker", None) == "robot_0")
    forged = KnowledgeResponse(1, 1, query.query_id, "robot_2", "robot_0", 1.0, 1.0, query.colour,
                               f"ephem/1 seq(sense(colour={'RGYB'[query.colour]}))")
    obs.step = 1
    _, _, states = brain.step(obs, [forged])
    rejects = [s for s in states if s.event == "reject"]
    assert rejects
    assert "cannot make progress" in rejects[0].reason
    assert brain.learned_mask() == 0
    assert query.colour in brain.queries  # still asking
