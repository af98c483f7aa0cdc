"""Behaviours one by one, the tree of each robot kind, and blackboard namespacing."""

from __future__ import annotations

import math
import random
import uuid

import py_trees
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from py_trees.common import Access, Status

from agent_helpers import ARENA, CONFIG, REACH, handler_string, make_brain, observe, teach
from ephem_agent.behaviours import (
    CONTEXT_KEY,
    Ask,
    Avoid,
    Deliver,
    Fetch,
    RobotBehaviour,
    RobotContext,
    Sense,
    Walk,
)
from ephem_core.messages import (
    ACTION_DROP,
    ACTION_NONE,
    ACTION_PICK,
    BLUE,
    COLOUR_LETTERS,
    COLOURS,
    GREEN,
    NO_TARGET,
    RED,
    YELLOW,
    KnowledgeQuery,
)
from ephem_agent.trees import KINDS, innate_colours

MAX_TURN = CONFIG.max_turn
CRUISE = CONFIG.cruise_speed


class Harness:
    """One robot context on the blackboard, and a way to tick one behaviour against it."""

    def __init__(self, namespace: str, ctx: RobotContext):
        self.namespace = namespace
        self.ctx = ctx

    def make(self, cls, *args):
        behaviour = cls(cls.__name__.lower(), self.namespace, *args)
        behaviour.setup()
        return behaviour

    def tick(self, behaviour, obs) -> Status:
        self.ctx.obs = obs
        self.ctx.reset_command()
        behaviour.tick_once()
        return behaviour.status


@pytest.fixture
def robot():
    namespace = "/bt_" + uuid.uuid4().hex[:8]
    ctx = RobotContext(name=namespace[1:], config=CONFIG, arena=ARENA, rng=random.Random(7))
    client = py_trees.blackboard.Client(name="test", namespace=namespace)
    client.register_key(key=CONTEXT_KEY, access=Access.WRITE)
    client.set(CONTEXT_KEY, ctx, overwrite=True)
    yield Harness(namespace, ctx)
    client.unregister(clear=True)


def assert_command(ctx, linear, angular, action=ACTION_NONE, target_id=NO_TARGET):
    assert ctx.linear == pytest.approx(linear, abs=1e-9)
    assert ctx.angular == pytest.approx(angular, abs=1e-9)
    assert ctx.action == action
    assert ctx.target_id == target_id


# ------------------------------------------------------------------ Avoid


def test_avoid_fails_with_nobody_near(robot):
    avoid = robot.make(Avoid)
    assert robot.tick(avoid, observe(0)) == Status.FAILURE
    assert_command(robot.ctx, 0.0, 0.0)
    # Exactly at avoid_distance is not too close.
    assert robot.tick(avoid, observe(0, robots=[(10.0 + CONFIG.avoid_distance, 10.0)])) == Status.FAILURE


def test_avoid_sidesteps_a_robot_dead_ahead_to_the_right(robot):
    avoid = robot.make(Avoid)
    status = robot.tick(avoid, observe(0, theta=0.0, robots=[(10.2, 10.0), (15.0, 15.0)]))
    assert status == Status.RUNNING
    # The escape point is a right angle to the right: turn at the limit, no speed yet.
    assert_command(robot.ctx, 0.0, -MAX_TURN)


def test_avoid_ignores_a_robot_behind_or_abeam(robot):
    avoid = robot.make(Avoid)
    assert robot.tick(avoid, observe(0, theta=0.0, robots=[(9.8, 10.0)])) == Status.FAILURE
    assert robot.tick(avoid, observe(1, theta=0.0, robots=[(10.0, 10.3)])) == Status.FAILURE
    # The nearest robot is behind, the next one ahead and too close: that one is avoided.
    assert robot.tick(avoid, observe(2, theta=0.0, robots=[(9.9, 10.0), (10.25, 10.0)])) == Status.RUNNING


def test_avoid_steps_right_of_a_robot_ahead_on_the_left_and_left_of_one_on_the_right(robot):
    avoid = robot.make(Avoid)
    assert robot.tick(avoid, observe(0, theta=0.0, robots=[(10.1, 10.3)])) == Status.RUNNING
    assert robot.ctx.angular == -MAX_TURN
    assert robot.ctx.linear > 0.9 * CRUISE
    assert robot.tick(avoid, observe(1, theta=0.0, robots=[(10.1, 9.7)])) == Status.RUNNING
    assert robot.ctx.angular == MAX_TURN
    assert robot.ctx.linear > 0.9 * CRUISE


def test_avoid_never_sidesteps_into_a_wall(robot):
    # Heading along the bottom wall (y = 0.2) with a robot dead ahead: right is the wall, so left.
    avoid = robot.make(Avoid)
    assert robot.tick(avoid, observe(0, 10.0, 0.2, theta=0.0, robots=[(10.2, 0.2)])) == Status.RUNNING
    assert robot.ctx.angular == MAX_TURN
    # Facing the wall with a robot ahead on its left: stepping right would go into the wall,
    # so it steps left, which from -1.5 rad (down) is a turn counter-clockwise, up and away.
    assert robot.tick(avoid, observe(1, 10.0, 0.2, theta=-1.5, robots=[(10.1, 0.05)])) == Status.RUNNING
    assert robot.ctx.angular == MAX_TURN


def test_avoid_gives_way_after_its_patience_for_as_long(robot):
    avoid = robot.make(Avoid)
    patience = CONFIG.avoid_patience
    blocked = {"theta": 0.0, "robots": [(10.2, 10.0)]}
    statuses = [robot.tick(avoid, observe(k, **blocked)) for k in range(3 * patience + 2)]
    running = [k for k, s in enumerate(statuses) if s == Status.RUNNING]
    assert running == list(range(patience)) + list(range(2 * patience + 1, 3 * patience + 1))
    # Nobody ahead resets the count.
    robot.ctx.avoid_run = robot.ctx.avoid_rest = 0
    for k in range(patience):
        robot.tick(avoid, observe(k, **blocked))
    robot.tick(avoid, observe(patience, theta=0.0))
    assert robot.tick(avoid, observe(patience + 1, **blocked)) == Status.RUNNING


# ------------------------------------------------------------------ Sense


@pytest.mark.parametrize(
    ("kwargs", "expected"),
    [
        ({}, Status.FAILURE),
        ({"targets": [(1, RED, 12.0, 10.0)]}, Status.SUCCESS),
        ({"targets": [(1, GREEN, 12.0, 10.0)]}, Status.FAILURE),
        ({"targets": [(1, GREEN, 11.0, 10.0), (2, RED, 12.0, 10.0)]}, Status.SUCCESS),
        ({"carrying": 5, "carrying_colour": RED}, Status.SUCCESS),
        ({"carrying": 5, "carrying_colour": GREEN, "targets": [(1, RED, 12.0, 10.0)]}, Status.FAILURE),
        ({"carrying": 5, "carrying_colour": RED, "targets": [(1, GREEN, 12.0, 10.0)]}, Status.SUCCESS),
    ],
    ids=["nothing", "sees-red", "sees-green", "sees-both", "carries-red", "carries-green-sees-red", "carries-red-sees-green"],
)
def test_sense(robot, kwargs, expected):
    sense = robot.make(Sense, RED)
    assert robot.tick(sense, observe(0, **kwargs)) == expected
    assert robot.ctx.sensed == ({RED} if expected == Status.SUCCESS else set())
    assert_command(robot.ctx, 0.0, 0.0)  # a condition commands nothing


# ------------------------------------------------------------------ Deliver


def deliver_red(robot):
    x, y = ARENA.zone_centre(RED)
    return robot.make(Deliver, RED, x, y, CONFIG.deliver_radius)


def test_deliver_fails_unless_carrying_its_colour(robot):
    deliver = deliver_red(robot)
    assert robot.tick(deliver, observe(0)) == Status.FAILURE
    assert robot.tick(deliver, observe(0, carrying=3, carrying_colour=GREEN)) == Status.FAILURE
    assert robot.tick(deliver, observe(0, targets=[(1, RED, 11.0, 10.0)])) == Status.FAILURE
    assert_command(robot.ctx, 0.0, 0.0)


def test_deliver_steers_to_the_zone(robot):
    deliver = deliver_red(robot)
    facing = math.atan2(1.0 - 10.0, 1.0 - 10.0)
    assert robot.tick(deliver, observe(0, theta=facing, carrying=3, carrying_colour=RED)) == Status.RUNNING
    assert_command(robot.ctx, CRUISE, 0.0)
    # Facing away by 135 degrees: turn at the limit, no forward speed.
    assert robot.tick(deliver, observe(1, theta=0.0, carrying=3, carrying_colour=RED)) == Status.RUNNING
    assert_command(robot.ctx, 0.0, -MAX_TURN)


@pytest.mark.parametrize("x", [1.0, 1.5, 1.0 + CONFIG.deliver_radius])
def test_deliver_drops_within_radius(robot, x):
    deliver = deliver_red(robot)
    assert robot.tick(deliver, observe(0, x=x, y=1.0, carrying=3, carrying_colour=RED)) == Status.SUCCESS
    assert_command(robot.ctx, 0.0, 0.0, ACTION_DROP)


def test_deliver_keeps_going_just_outside_radius(robot):
    deliver = deliver_red(robot)
    x = 1.0 + CONFIG.deliver_radius + 1e-6
    assert robot.tick(deliver, observe(0, x=x, y=1.0, theta=math.pi, carrying=3, carrying_colour=RED)) == Status.RUNNING
    assert robot.ctx.action == ACTION_NONE
    assert robot.ctx.linear == pytest.approx(CRUISE)


# ------------------------------------------------------------------ Fetch


def test_fetch_fails_when_carrying_or_nothing_of_its_colour(robot):
    fetch = robot.make(Fetch, RED, REACH)
    assert robot.tick(fetch, observe(0)) == Status.FAILURE
    assert robot.tick(fetch, observe(0, targets=[(1, GREEN, 11.0, 10.0)])) == Status.FAILURE
    assert robot.tick(fetch, observe(0, carrying=4, carrying_colour=RED, targets=[(1, RED, 11.0, 10.0)])) == Status.FAILURE
    assert_command(robot.ctx, 0.0, 0.0)


def test_fetch_approaches_nearest_of_its_colour(robot):
    fetch = robot.make(Fetch, RED, REACH)
    targets = [(1, GREEN, 10.1, 10.0), (2, RED, 10.0, 12.0), (3, RED, 14.0, 10.0)]
    assert robot.tick(fetch, observe(0, theta=0.0, targets=targets)) == Status.RUNNING
    # Target 2 is straight to the left: turn left at the limit.
    assert robot.ctx.angular == MAX_TURN
    assert robot.ctx.linear == pytest.approx(0.0, abs=1e-9)
    assert robot.ctx.action == ACTION_NONE
    assert robot.ctx.target_id == NO_TARGET


def test_fetch_drives_when_facing(robot):
    fetch = robot.make(Fetch, RED, REACH)
    assert robot.tick(fetch, observe(0, theta=0.0, targets=[(9, RED, 12.0, 10.0)])) == Status.RUNNING
    assert_command(robot.ctx, CRUISE, 0.0)


@pytest.mark.parametrize("dx", [0.0, 0.1, REACH - 1e-9])
def test_fetch_picks_within_reach(robot, dx):
    fetch = robot.make(Fetch, RED, REACH)
    status = robot.tick(fetch, observe(0, targets=[(1, GREEN, 10.0, 10.05), (42, RED, 10.0 + dx, 10.0)]))
    assert status == Status.RUNNING  # RUNNING until the world reports the target carried
    assert_command(robot.ctx, 0.0, 0.0, ACTION_PICK, 42)


# ------------------------------------------------------------------ Ask


def test_ask_notes_unknown_colours_once_in_order(robot):
    ask = robot.make(Ask)
    robot.ctx.known.add(GREEN)
    targets = [(1, RED, 11.0, 10.0), (2, GREEN, 12.0, 10.0), (3, RED, 13.0, 10.0), (4, BLUE, 14.0, 10.0)]
    assert robot.tick(ask, observe(0, targets=targets)) == Status.FAILURE
    assert robot.ctx.asked == [RED, BLUE]
    assert_command(robot.ctx, 0.0, 0.0)


def test_ask_fails_silently_with_nothing_unknown(robot):
    ask = robot.make(Ask)
    assert robot.tick(ask, observe(0)) == Status.FAILURE
    assert robot.ctx.asked == []
    robot.ctx.known.update(COLOURS)
    assert robot.tick(ask, observe(1, targets=[(1, YELLOW, 11.0, 10.0)])) == Status.FAILURE
    assert robot.ctx.asked == []


# ------------------------------------------------------------------ Walk


def test_walk_keeps_a_random_turn_for_a_period(robot):
    walk = robot.make(Walk)
    reference = random.Random(7)  # the harness context's seed
    period = CONFIG.walk_turn_period
    turns = []
    for k in range(2 * period + 1):
        assert robot.tick(walk, observe(k)) == Status.RUNNING
        assert robot.ctx.linear == CRUISE
        turns.append(robot.ctx.angular)
    expected = [reference.uniform(-MAX_TURN, MAX_TURN) / 2.0 for _ in range(3)]
    assert turns[:period] == [expected[0]] * period
    assert turns[period : 2 * period] == [expected[1]] * period
    assert turns[2 * period] == expected[2]
    assert all(abs(t) <= MAX_TURN / 2.0 for t in turns)


def test_walk_turns_back_from_walls(robot):
    walk = robot.make(Walk)
    # Near the west wall facing east: head for the centre, straight on.
    assert robot.tick(walk, observe(0, x=0.2, y=10.0, theta=0.0)) == Status.RUNNING
    assert_command(robot.ctx, CRUISE, 0.0)
    assert robot.ctx.walk_countdown == 0
    # In the north-east corner facing east: turn hard towards the centre.
    assert robot.tick(walk, observe(1, x=19.8, y=19.8, theta=0.0)) == Status.RUNNING
    assert_command(robot.ctx, 0.0, -MAX_TURN)


# ------------------------------------------------------------------ status table

ALLOWED = {
    Avoid: {Status.RUNNING, Status.FAILURE},
    Sense: {Status.SUCCESS, Status.FAILURE},
    Deliver: {Status.SUCCESS, Status.RUNNING, Status.FAILURE},
    Fetch: {Status.RUNNING, Status.FAILURE},
    Ask: {Status.FAILURE},
    Walk: {Status.RUNNING},
}

coords = st.floats(0.0, 20.0, allow_nan=False)
observations = st.builds(
    lambda step, x, y, theta, targets, robots, carry: observe(
        step, x, y, theta, targets=[(i, c, tx, ty) for i, (c, tx, ty) in enumerate(targets)], robots=robots,
        carrying=-1 if carry is None else 77, carrying_colour=255 if carry is None else carry,
    ),
    st.integers(0, 10**6),
    coords,
    coords,
    st.floats(-math.pi, math.pi),
    st.lists(st.tuples(st.sampled_from(COLOURS), coords, coords), max_size=4),
    st.lists(st.tuples(coords, coords), max_size=3),
    st.none() | st.sampled_from(COLOURS),
)


@settings(max_examples=150, deadline=None)
@given(obs=observations, colour=st.sampled_from(COLOURS))
def test_statuses_and_commands_stay_within_the_table(obs, colour):
    namespace = "/bt_table"
    ctx = RobotContext(name="table", config=CONFIG, arena=ARENA, rng=random.Random(3), known={GREEN})
    client = py_trees.blackboard.Client(name="table", namespace=namespace)
    client.register_key(key=CONTEXT_KEY, access=Access.WRITE)
    client.set(CONTEXT_KEY, ctx, overwrite=True)
    harness = Harness(namespace, ctx)
    zx, zy = ARENA.zone_centre(colour)
    behaviours = [
        harness.make(Avoid), harness.make(Sense, colour), harness.make(Deliver, colour, zx, zy, 0.75),
        harness.make(Fetch, colour, REACH), harness.make(Ask), harness.make(Walk),
    ]
    try:
        for behaviour in behaviours:
            status = harness.tick(behaviour, obs)
            assert status in ALLOWED[type(behaviour)], (type(behaviour).__name__, status)
            assert 0.0 <= ctx.linear <= CRUISE
            assert abs(ctx.angular) <= MAX_TURN
            assert ctx.action in (ACTION_NONE, ACTION_PICK, ACTION_DROP)
            if ctx.action == ACTION_PICK:
                assert ctx.target_id in obs.target_ids
    finally:
        client.unregister(clear=True)


# ------------------------------------------------------------------ trees per kind

EXPECTED_HANDLERS = {"I": [], "M": ["R", "G", "Y", "B"], "R": ["R"], "G": ["G"], "Y": ["Y"], "B": ["B"]}


def tree_outline(text: str) -> list[tuple[int, str]]:
    """(indent, name) per line of a py_trees unicode_tree, symbols stripped."""
    rows = []
    for line in text.splitlines():
        if line.strip():
            rows.append((len(line) - len(line.lstrip()), line.split()[-1]))
    return rows


def expected_outline(name: str, letters: list[str]) -> list[tuple[int, str]]:
    rows = [(0, name), (4, "ask"), (4, "avoid"), (4, "knowledge")]
    for letter in letters:
        rows += [(8, f"handle_{letter}"), (12, f"sense_{letter}"), (12, "sel"), (16, f"deliver_{letter}"), (16, f"fetch_{letter}")]
    return rows + [(4, "walk")]


@pytest.mark.parametrize("kind", KINDS)
def test_tree_of_each_kind(brains, kind):
    brain = brains("robot_3", kind)
    letters = EXPECTED_HANDLERS[kind]
    assert sorted(brain.innate) == sorted(COLOUR_LETTERS.index(c) for c in letters) == sorted(innate_colours(kind))

    text = py_trees.display.unicode_tree(brain.tree.root)
    print(f"--- tree of a {kind} robot ---\n{text}")
    assert brain.tree_text() == text
    assert tree_outline(text) == expected_outline("robot_3", letters)

    root = brain.tree.root
    assert isinstance(root, py_trees.composites.Selector)
    assert root.memory is False
    assert [type(c) for c in root.children] == [Ask, Avoid, py_trees.composites.Selector, Walk]
    assert root.children[2] is brain.knowledge
    assert brain.knowledge.memory is False
    for composite in root.iterate():
        if isinstance(composite, py_trees.composites.Composite):
            assert composite.memory is False, composite.name

    for letter, handler in zip(letters, brain.knowledge.children, strict=True):
        colour = COLOUR_LETTERS.index(letter)
        sense, sel = handler.children
        deliver, fetch = sel.children
        assert isinstance(handler, py_trees.composites.Sequence)
        assert isinstance(sense, Sense)
        assert sense.colour == colour
        assert isinstance(deliver, Deliver)
        assert (deliver.x, deliver.y) == ARENA.zone_centre(colour)
        assert deliver.radius == CONFIG.deliver_radius
        assert isinstance(fetch, Fetch)
        assert fetch.reach == REACH
        assert brain.strings[colour] == handler_string(colour)
    assert sorted(brain.strings) == sorted(brain.innate)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("colour", COLOURS)
def test_each_kind_fetches_what_it_knows_and_asks_for_the_rest(brains, kind, colour):
    brain = brains("robot_4", kind)
    # The target is straight to the left: a fetch turns left hard; a walk drives on.
    command, outbox, _ = brain.step(observe(0, theta=0.0, targets=[(5, colour, 10.0, 13.0)]), [])
    if colour in brain.innate:
        assert outbox == []
        assert command.angular == MAX_TURN
        assert command.linear == pytest.approx(0.0, abs=1e-9)
    else:
        assert [(type(m), m.colour) for m in outbox] == [(KnowledgeQuery, colour)]
        assert command.linear == CRUISE
        assert abs(command.angular) <= MAX_TURN / 2
    assert command.knowledge_sent == len(outbox)


def test_priorities_avoid_then_carried_colour_then_colour_order(brains):
    brain = brains("robot_5", "M")
    facing_red_zone = math.atan2(-9.0, -9.0)
    carrying = {"carrying": 8, "carrying_colour": RED, "targets": [(1, BLUE, 10.0, 11.0)]}
    # Carrying red and seeing blue: deliver red (straight on to the red zone).
    command, _, _ = brain.step(observe(0, theta=facing_red_zone, **carrying), [])
    assert command.linear == pytest.approx(CRUISE)
    assert command.angular == pytest.approx(0.0, abs=1e-9)
    # The same with a robot right in front: avoid wins.
    command, _, _ = brain.step(observe(1, theta=facing_red_zone, robots=[(9.9, 9.9)], **carrying), [])
    assert command.linear == pytest.approx(0.0, abs=1e-9)
    assert abs(command.angular) == MAX_TURN
    # Free, blue nearer than red: the knowledge selector tries colours in order R, G, Y, B.
    command, _, _ = brain.step(observe(2, theta=0.0, targets=[(1, BLUE, 10.1, 10.0), (2, RED, 10.0, 12.0)]), [])
    assert command.angular == MAX_TURN  # turning left to the red one, not picking the blue one


def test_learned_subtrees_hang_after_innate_in_colour_order(brains):
    brain = brains("robot_6", "G")
    teach(brain, BLUE, 10)
    teach(brain, RED, 20)
    assert [c.name for c in brain.knowledge.children] == ["handle_G", "handle_R", "handle_B"]
    assert tree_outline(brain.tree_text()) == expected_outline("robot_6", ["G", "R", "B"])
    assert brain.strings[BLUE] == handler_string(BLUE)
    assert brain.strings[RED] == handler_string(RED)


# ------------------------------------------------------------------ namespacing


def test_each_brain_has_its_own_blackboard_entry(brains):
    a, b = brains("robot_0", "M"), brains("robot_1", "I")
    storage = py_trees.blackboard.Blackboard.storage
    assert storage["/robot_0/context"] is a.ctx
    assert storage["/robot_1/context"] is b.ctx
    for brain in (a, b):
        behaviours = [n for n in brain.tree.root.iterate() if isinstance(n, RobotBehaviour)]
        assert behaviours
        assert all(n.ctx is brain.ctx for n in behaviours)
        assert all(n.namespace == "/" + brain.name for n in behaviours)


def test_two_brains_in_one_process_do_not_interfere(brains):
    def walk_obs(k):
        return observe(k, x=10.0 + 0.001 * k, y=10.0)

    def busy_obs(k):
        if k % 50 < 25:
            return observe(k, x=5.0, y=5.0, targets=[(k, k % 4, 6.0, 5.0)], robots=[(5.1, 5.0)] if k % 7 == 0 else [])
        return observe(k, x=5.0, y=5.0, carrying=1, carrying_colour=k % 4)

    alone = make_brain("robot_0", "I", seed=11)
    solo = [alone.step(walk_obs(k), [])[0] for k in range(300)]
    alone.close()

    a = brains("robot_0", "I", seed=11)
    b = brains("robot_1", "M", seed=12)
    c = brains("robot_2", "I", seed=13)
    mixed = []
    for k in range(300):
        mixed.append(a.step(walk_obs(k), [])[0])
        b.step(busy_obs(k), [])
        if k == 100:
            teach(c, RED, k)  # a graft in another brain, mid-run
    assert c.known == {RED}
    assert mixed == solo


def test_a_graft_in_one_brain_leaves_the_other_alone(brains):
    a, b = brains("robot_0", "I"), brains("robot_1", "I")
    teach(a, RED, 10)
    assert a.known == {RED}
    assert b.known == set()
    assert [c.name for c in b.knowledge.children] == []
    _, outbox, _ = b.step(observe(12, targets=[(1, RED, 11.0, 10.0)]), [])
    assert [(type(m), m.colour, m.asker) for m in outbox] == [(KnowledgeQuery, RED, "robot_1")]
