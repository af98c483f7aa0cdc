"""fast_tick must leave every behaviour exactly as py_trees' own tick would."""

from __future__ import annotations

import random

import py_trees
import pytest

from ephem_agent import fast_tick
from ephem_core.arena import ArenaGeometry
from ephem_agent.brain import Brain
from ephem_core.config.brain import OPEN_WINDOW_MODEL, BrainConfig
from ephem_core.messages import NO_COLOUR, NO_TARGET, KnowledgeResponse, Observation
from ephem_agent.subtree import colour_handler
from ephem_agent.codec import serialize

ARENA = ArenaGeometry(10.0, 10.0, 2.0)


def random_observation(rng: random.Random, step: int) -> Observation:
    x, y = rng.uniform(0.2, 9.8), rng.uniform(0.2, 9.8)
    carrying = rng.random() < 0.3
    colour = rng.randrange(4)
    n_targets = rng.choice([0, 0, 1, 2, 3])
    targets = [rng.randrange(4) for _ in range(n_targets)]
    target_xy: list[float] = []
    for _ in targets:
        near = rng.random() < 0.3
        target_xy += [x + rng.uniform(-0.2, 0.2), y] if near else [rng.uniform(0, 10), rng.uniform(0, 10)]
    n_robots = rng.choice([0, 0, 1, 2])
    robot_xy: list[float] = []
    for _ in range(n_robots):
        robot_xy += [x + rng.uniform(-1, 1), y + rng.uniform(-1, 1)]
    if carrying and rng.random() < 0.3:
        x, y = ARENA.zone_centre(colour)  # at its zone: the drop branch
    return Observation(
        step=step, knowledge_expected=0, x=x, y=y, theta=rng.uniform(-3.1, 3.1),
        carrying=100 if carrying else NO_TARGET, carrying_colour=colour if carrying else NO_COLOUR,
        target_ids=list(range(n_targets)), target_colours=targets, target_xy=target_xy, robot_xy=robot_xy,
    )


def statuses(brain: Brain) -> list[tuple[str, str, str | None]]:
    return [
        (node.name, node.status.name, getattr(node, "current_child", None) and node.current_child.name)
        for node in brain.tree.root.iterate()
    ]


@pytest.mark.parametrize("kind", ["I", "M", "R", "B"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_fast_tick_matches_py_trees(kind: str, seed: int) -> None:
    config = BrainConfig(comm_range=100.0, memory_duration=150, check_period=10, memory_size=2)
    fast = Brain(f"robot_{seed}0", kind, config, ARENA, seed)
    slow = Brain(f"robot_{seed}1", kind, config, ARENA, seed)
    slow.py_trees_tick = True
    rng = random.Random(seed)
    try:
        for step in range(1500):
            obs = random_observation(rng, step)
            inbox = []
            # Answer an open query now and then, so grafts, evictions and forgetting happen.
            for brain in (fast,):
                for colour, query in brain.queries.items():
                    if rng.random() < 0.2:
                        zx, zy = ARENA.zone_centre(colour)
                        text = serialize(colour_handler(colour, zx, zy, 0.75, 0.25))
                        inbox.append(KnowledgeResponse(step - 1, step, query.query_id, "robot_99",
                                                       brain.name, obs.x, obs.y, colour, text))
            out_fast = fast.step(obs, inbox)
            out_slow = slow.step(obs, [KnowledgeResponse(m.step, m.seq, m.query_id, m.responder, slow.name,
                                                         m.x, m.y, m.colour, m.subtree) for m in inbox])
            assert out_fast[0] == out_slow[0], f"command differs at step {step}"
            assert [type(m) for m in out_fast[1]] == [type(m) for m in out_slow[1]]
            assert [(s.event, s.learned_mask) for s in out_fast[2]] == [(s.event, s.learned_mask) for s in out_slow[2]]
            assert [s[1:] for s in statuses(fast)] == [s[1:] for s in statuses(slow)], f"statuses at step {step}"
    finally:
        fast.close()
        slow.close()


def test_fast_tick_rejects_other_composites() -> None:
    parallel = py_trees.composites.Parallel("p", policy=py_trees.common.ParallelPolicy.SuccessOnAll(),
                                            children=[py_trees.behaviours.Success("s")])
    with pytest.raises(TypeError, match="Parallel"):
        fast_tick.tick(parallel)


def sticky_observation(rng: random.Random, step: int, previous: Observation | None) -> Observation:
    """Observations that change slowly, as in a trial: long runs of walking idle and of carrying to a zone.

    A carrier moves a little towards its zone each step and arrives now and then; now and then a target
    comes into sight or another robot comes close, which ends the run of steady ticks.
    """
    if previous is None or rng.random() < 0.03:  # a new situation: carrying some colour, or free
        carrying = rng.random() < 0.6
        colour = rng.randrange(4)
        x, y = rng.uniform(0.5, 9.5), rng.uniform(0.5, 9.5)
    else:
        carrying, colour = previous.carrying != NO_TARGET, previous.carrying_colour
        x, y = previous.x, previous.y
        if carrying:
            zx, zy = ARENA.zone_centre(colour)
            x, y = x + 0.15 * (zx - x), y + 0.15 * (zy - y)  # reaches the zone within a few dozen steps
    targets = [rng.randrange(4)] if rng.random() < 0.15 else []
    robot_xy = [x + 0.2, y] if rng.random() < 0.05 else []
    return Observation(
        step=step, knowledge_expected=0, x=x, y=y, theta=rng.uniform(-3.1, 3.1),
        carrying=100 if carrying else NO_TARGET, carrying_colour=colour if carrying else NO_COLOUR,
        target_ids=list(range(len(targets))), target_colours=targets,
        target_xy=[v for _ in targets for v in (rng.uniform(0, 10), rng.uniform(0, 10))], robot_xy=robot_xy,
    )


@pytest.mark.parametrize("kind", ["I", "M", "R", "B"])
@pytest.mark.parametrize("seed", [1, 2])
def test_steady_ticks_match_py_trees(kind: str, seed: int) -> None:
    """Long runs of walking and carrying steps: the replayed ticks (ephem_agent.steady) leave py_trees' statuses."""
    config = BrainConfig(**{**OPEN_WINDOW_MODEL, "comm_range": 100.0})  # the replay serves this model only
    fast = Brain(f"robot_{seed}0", kind, config, ARENA, seed)
    slow = Brain(f"robot_{seed}1", kind, config, ARENA, seed)
    slow.py_trees_tick = True
    replayed = {"walking": 0, "walking, unknown colour in sight": 0, "carrying": 0}
    replay = fast.steady.replay

    def counting_replay(state, obs, ctx):
        done = replay(state, obs, ctx)
        if done:
            replayed["carrying" if state >= 0 else "walking, unknown colour in sight" if obs.target_colours
                     else "walking"] += 1
        return done

    fast.steady.replay = counting_replay
    rng = random.Random(seed)
    obs = None
    try:
        for step in range(3000):
            obs = sticky_observation(rng, step, obs)
            out_fast, out_slow = fast.step(obs, []), slow.step(obs, [])
            assert out_fast[0] == out_slow[0], f"command differs at step {step}"
            assert (fast.ctx.avoid_run, fast.ctx.walk_countdown) == (slow.ctx.avoid_run, slow.ctx.walk_countdown)
            assert [s[1:] for s in statuses(fast)] == [s[1:] for s in statuses(slow)], f"statuses at step {step}"
    finally:
        fast.close()
        slow.close()
    # Every steady state was replayed many times (an I robot knows no colour, so it never carries; an R or
    # B robot knows one of the four it carries; an M robot knows every colour, so never sees an unknown one).
    assert replayed["walking"] > 300, replayed
    assert kind == "I" or replayed["carrying"] > 20, replayed
    assert kind == "M" or replayed["walking, unknown colour in sight"] > 30, replayed
