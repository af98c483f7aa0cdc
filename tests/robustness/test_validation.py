"""What comes off the wire is checked before the core sees it (issue 15, items 7 and 8), without ROS.

The same checks run in the agent node and the world node (whatever the
transport); these tests hold them against everything an honest trial sends,
and against the forged inputs that broke robots.
"""

from __future__ import annotations

import dataclasses
import math

from ephem_agent.codec import MAX_LENGTH
from ephem_bringup.engine import run_trial
from ephem_core import validation
from ephem_core.config import load_experiment
from ephem_core.messages import Command, KnowledgeQuery, KnowledgeResponse, Observation
from ephem_world.lockstep import WorldRunner

from .helpers import DEMO, ListSink


def demo_observations(steps: int = 300) -> tuple[int, list[Observation]]:
    """Every observation of the demo world's first steps, robots moving straight ahead."""
    spec = load_experiment(DEMO).spec("demo", 0, steps)
    runner = WorldRunner(spec.world, spec.seed)
    out: list[Observation] = []
    for step in range(steps):
        observations = runner.begin(step, 0)
        out += observations
        runner.end(step, [Command(step, linear=0.5, angular=0.3 * (i % 3 - 1)) for i in range(len(observations))])
    return len(spec.kinds), out


def test_every_honest_observation_passes():
    robots, observations = demo_observations()
    problems = {validation.observation_problem(o, robots, [0] * robots) for o in observations}
    assert problems == {""}, problems
    assert any(o.robot_xy for o in observations)
    assert any(o.target_ids for o in observations)


def test_forged_observations_are_refused():
    robots, observations = demo_observations(5)
    honest = next(o for o in observations if o.target_ids) if any(o.target_ids for o in observations) \
        else observations[0]
    forged = {
        "a 1-element robot_xy (IndexError in the brain)": dataclasses.replace(honest, robot_xy=[1.0]),
        "more robots seen than exist": dataclasses.replace(honest, robot_xy=[0.0] * (2 * robots)),
        "mismatched target arrays": dataclasses.replace(honest, target_ids=[1, 2], target_colours=[0],
                                                        target_xy=[0.0, 0.0]),
        "a NaN pose": dataclasses.replace(honest, x=math.nan),
        "an infinite neighbour": dataclasses.replace(honest, robot_xy=[math.inf, 0.0]),
        "colour 7": dataclasses.replace(honest, target_ids=[1], target_colours=[7], target_xy=[0.0, 0.0]),
        "carrying without colour": dataclasses.replace(honest, carrying=3, carrying_colour=255),
    }
    for name, observation in forged.items():
        assert validation.observation_problem(observation, robots, [0] * robots), name
    assert validation.observation_problem(honest, robots, [0] * (robots - 1))  # knowledge_sent of the wrong size
    assert validation.observation_problem(dataclasses.replace(honest, knowledge_expected=1000), robots,
                                          [1000] + [0] * (robots - 1))
    bound = validation.max_messages_per_step(robots)
    for sent in ([0] * (robots - 1) + [bound + 1], [-1] + [0] * (robots - 1)):  # any robot's entry, first or last
        assert "outside" in validation.observation_problem(dataclasses.replace(honest, knowledge_expected=sum(sent)),
                                                           robots, sent)
    assert not validation.observation_problem(dataclasses.replace(honest, knowledge_expected=bound), robots,
                                              [0] * (robots - 1) + [bound])


def test_observation_window():
    """Item 7: an observation stamped 2^32 - 1 idled robot_3 for the rest of the trial."""
    assert validation.observation_window(2**32 - 1, 10, 11)
    assert validation.observation_window(10, 10, 11)  # done already
    assert not validation.observation_window(11, 10, 10)  # may overtake its /clock by one
    assert not validation.observation_window(12, 10, 12)  # the world moved on (robot was missing)
    assert not validation.observation_window(0, -1, -1)  # start
    assert not validation.observation_window(2000, -1, 2000)  # a restarted robot joins a running trial
    assert validation.observation_window(2000, -1, 0)
    # Without /clock (the batch transport's hosted robots): one step at a time after the first.
    assert not validation.observation_window(11, 10, -1)
    assert not validation.observation_window(5000, -1, -1)
    assert validation.observation_window(12, 10, -1)
    assert validation.observation_window(2**32 - 1, 10, -1)


def test_knowledge_window_and_fields():
    """Item 6: stamps for steps k+1 and k+2 took the slots before the genuine messages."""
    assert not validation.knowledge_window(9, 10)
    assert not validation.knowledge_window(10, 10)
    assert validation.knowledge_window(11, 10)
    assert validation.knowledge_window(12, 10)
    assert validation.knowledge_window(8, 10)
    assert validation.knowledge_window(2**32 - 1, 10)
    robots = frozenset(f"robot_{i}" for i in range(3))
    query = KnowledgeQuery(5, 1, 1, "robot_0", 0.0, 0.0, 0)
    assert not validation.knowledge_problem(query, robots, 3)
    assert validation.knowledge_problem(dataclasses.replace(query, asker="rogue_7"), robots, 3)
    assert validation.knowledge_problem(dataclasses.replace(query, seq=13), robots, 3)
    assert validation.knowledge_problem(dataclasses.replace(query, colour=9), robots, 3)
    assert validation.knowledge_problem(dataclasses.replace(query, x=math.nan), robots, 3)
    response = KnowledgeResponse(5, 1, 1, "robot_2", "robot_0", 0.0, 0.0, 0, "ephem/1 x")
    assert not validation.knowledge_problem(response, robots, 3)
    assert validation.knowledge_problem(dataclasses.replace(response, asker="nobody"), robots, 3)
    assert validation.knowledge_problem(dataclasses.replace(response, subtree="x" * (MAX_LENGTH + 1)), robots, 3)
    assert validation.MAX_SUBTREE == MAX_LENGTH


def test_commands_are_bounded():
    """Item 8: a forged command's knowledge_sent=1000 made every robot wait for messages nobody sent."""
    assert not validation.command_problem(Command(4, 0.5, -0.2, 1, 3, 2), 4, 10)
    assert validation.command_problem(Command(4, knowledge_sent=1000), 4, 10)
    assert validation.command_problem(Command(5), 4, 10)
    assert validation.command_problem(Command(4, linear=math.nan), 4, 10)
    assert validation.command_problem(Command(4, action=9), 4, 10)


def test_every_honest_command_and_message_passes():
    """The bounds hold for everything a clean demo trial sends (inproc: the same brains)."""
    spec = load_experiment(DEMO).spec("demo", 0, 1000)
    sink = ListSink()
    run_trial(spec, sinks=[sink])
    robots = frozenset(spec.robot_names)
    messages = [m for topic, _, m in sink.messages if topic in ("/knowledge/query", "/knowledge/response")]
    assert messages
    assert all(not validation.knowledge_problem(m, robots, len(robots)) for m in messages)
    per_step: dict[tuple[str, int], int] = {}
    for m in messages:
        key = (m.asker if isinstance(m, KnowledgeQuery) else m.responder, m.step)
        per_step[key] = per_step.get(key, 0) + 1
    assert max(per_step.values()) <= validation.max_messages_per_step(len(robots))


def test_a_batch_is_clean_exactly_when_each_observation_is():
    """validation.observations_clean (one check per batch) agrees with observation_problem (one per robot)."""
    robots, observations = demo_observations(40)
    sent = [0] * robots
    steps = [[dataclasses.replace(o, knowledge_sent=sent) for o in observations[i:i + robots]]
             for i in range(0, len(observations), robots)]
    assert all(validation.observations_clean(step, robots) for step in steps)
    honest = steps[-1]
    with_targets = next(i for i, o in enumerate(honest) if o.target_ids) if any(o.target_ids for o in honest) else 0
    o = honest[with_targets]
    forgeries = [
        dataclasses.replace(o, robot_xy=[1.0]),
        dataclasses.replace(o, robot_xy=[0.0] * (2 * robots)),
        dataclasses.replace(o, target_ids=[1, 2], target_colours=[0], target_xy=[0.0, 0.0]),
        dataclasses.replace(o, x=math.nan), dataclasses.replace(o, y=math.inf), dataclasses.replace(o, theta=math.nan),
        dataclasses.replace(o, robot_xy=[math.inf, 0.0]),
        dataclasses.replace(o, target_ids=[1], target_colours=[7], target_xy=[0.0, 0.0]),
        dataclasses.replace(o, target_ids=[1], target_colours=[0], target_xy=[math.nan, 0.0]),
        dataclasses.replace(o, carrying=3, carrying_colour=255), dataclasses.replace(o, carrying=-1, carrying_colour=2),
        dataclasses.replace(o, carrying_colour=9),
        dataclasses.replace(o, knowledge_sent=[0] * (robots - 1)),
        dataclasses.replace(o, knowledge_expected=1),
        dataclasses.replace(o, knowledge_sent=[-1] + [1] * (robots - 1), knowledge_expected=robots - 2),
        dataclasses.replace(o, knowledge_sent=[10 ** 6] + [0] * (robots - 1), knowledge_expected=10 ** 6),
    ]
    for forged in forgeries:
        batch = honest[:with_targets] + [forged] + honest[with_targets + 1:]
        each = all(not validation.observation_problem(b, robots, b.knowledge_sent) for b in batch)
        assert not each, forged
        assert validation.observations_clean(batch, robots) == each, forged


def test_a_command_batch_is_clean_exactly_when_each_command_is():
    """validation.commands_clean (one check per batch) agrees with command_problem (one per command)."""
    honest = [Command(4, 0.5, -0.2, 1, 3, 2), Command(4, 0.0, 0.0, 0, -1, 0), Command(4, -0.3, 0.1, 2, 5, 40)]
    assert validation.commands_clean(honest, 4, 10)
    assert validation.commands_clean([], 4, 10)
    for forged in (Command(4, knowledge_sent=1000), Command(4, knowledge_sent=-1), Command(5), Command(3),
                   Command(4, linear=math.nan), Command(4, angular=math.inf), Command(4, linear=-2e3),
                   Command(4, angular=2e3), Command(4, action=9)):
        for position in range(len(honest) + 1):
            batch = honest[:position] + [forged] + honest[position:]
            each = all(not validation.command_problem(c, 4, 10) for c in batch)
            assert not each, forged
            assert validation.commands_clean(batch, 4, 10) == each, forged
