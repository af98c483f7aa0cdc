"""World rules: placement, kinematics limits, walls, sensing, pick/drop/delivery, collisions."""

import math

import numpy as np
import pytest

from ephem_core.messages import (
    ACTION_DROP,
    ACTION_PICK,
    BLUE,
    COLLISION,
    DELIVERY,
    DROP,
    GREEN,
    NO_COLOUR,
    NO_TARGET,
    PICKUP,
    RED,
    ROBOT_MISSING,
    ROBOT_REJOINED,
    YELLOW,
    Command,
    WorldEvent,
)
from ephem_core.config.world import EARLIER_WORLD, WorldConfig
from ephem_world.world import CARRIED, DELIVERED, FREE, World, wrap_angle


def earlier_world(**changes):
    """The world these tests were written for (EARLIER_WORLD: a 20 m arena, corner zones), with changes."""
    return WorldConfig(**{**EARLIER_WORLD, **changes})

def make_world(n_robots=3, target_counts=(2, 2, 2, 2), seed=0, **kw):
    # The rules below were written for a 1 m/s robot that senses 2 m (the calibrated defaults: 0.55, 3).
    kw = {"max_speed": 1.0, "sensing_range": 2.0, "robot_sensing_range": 2.0, **kw}
    cfg = earlier_world(n_robots=n_robots, target_counts=target_counts, **kw)
    return World(cfg, np.random.default_rng(seed))


def park_all(w):
    """Put every robot and target far apart in the arena middle band, heading 0."""
    w.robot_x[:] = 5.0 + np.arange(w.n_robots) * 3.0
    w.robot_y[:] = 10.0
    w.robot_theta[:] = 0.0
    w.target_x[:] = 4.0 + np.arange(w.n_targets) * 1.5
    w.target_y[:] = 17.0
    w._contacts = w._contact_keys()


def idle(w, step=0):
    return [Command(step) for _ in range(w.n_robots)]


def with_cmd(w, i, step=0, **kw):
    cmds = idle(w, step)
    cmds[i] = Command(step, **kw)
    return cmds


# ---------------------------------------------------------------- placement


def test_initial_placement_outside_zones_inside_margin():
    w = make_world(n_robots=200, target_counts=(100, 100, 100, 100), seed=3)
    c, r = w.config, w.config.robot_radius
    for x, y in ((w.target_x, w.target_y), (w.robot_x, w.robot_y)):
        assert np.all(w.zone_of(x, y) == -1)
        assert np.all((x >= r) & (x <= c.arena_width - r) & (y >= r) & (y <= c.arena_height - r))
    assert np.all((w.robot_theta >= -math.pi) & (w.robot_theta < math.pi))
    assert np.all(w.target_status == FREE)
    assert np.all(w.carrying == NO_TARGET)
    # ids by colour blocks
    assert w.target_colour.tolist() == [0] * 100 + [1] * 100 + [2] * 100 + [3] * 100


def test_zone_of_matches_config():
    w = make_world()
    c = w.config
    for colour in (RED, GREEN, YELLOW, BLUE):
        x, y = c.zone_centre(colour)
        assert w.zone_of(np.array([x]), np.array([y])).tolist() == [colour]
        assert w.in_zone(np.array([colour]), np.array([x]), np.array([y])).tolist() == [True]
    assert w.zone_of(np.array([10.0]), np.array([10.0])).tolist() == [-1]


# --------------------------------------------------------------- kinematics


def test_speed_clipped_to_max_and_no_reverse():
    w = make_world()
    park_all(w)
    c = w.config
    x0 = w.robot_x.copy()
    w.apply(0, [Command(0, linear=50.0), Command(0, linear=-3.0), Command(0, linear=0.4)])
    dx = w.robot_x - x0
    assert dx[0] == pytest.approx(c.max_speed * c.dt, rel=1e-12)
    assert dx[1] == 0.0
    assert dx[2] == pytest.approx(0.4 * c.dt, rel=1e-12)
    assert np.all(w.robot_y == 10.0)


def test_turn_clipped_and_applied_before_translation():
    w = make_world()
    park_all(w)
    c = w.config
    x0, y0 = w.robot_x.copy(), w.robot_y.copy()
    w.apply(0, [Command(0, 1.0, 100.0), Command(0, 1.0, -100.0), Command(0, 0.0, 1.0)])
    assert w.robot_theta.tolist() == pytest.approx([c.max_turn * c.dt, -c.max_turn * c.dt, c.dt])
    th = c.max_turn * c.dt
    assert w.robot_x[0] - x0[0] == pytest.approx(c.dt * math.cos(th), rel=1e-12)
    assert w.robot_y[0] - y0[0] == pytest.approx(c.dt * math.sin(th), rel=1e-12)
    assert w.robot_y[1] - y0[1] == pytest.approx(-c.dt * math.sin(th), rel=1e-12)
    assert w.robot_x[2] == x0[2]


def test_heading_wraps_to_half_open_interval():
    w = make_world()
    park_all(w)
    w.robot_theta[:] = [math.pi - 0.001, -math.pi + 0.001, 0.0]
    w.apply(0, [Command(0, 0.0, 3.0), Command(0, 0.0, -3.0), Command(0, 0.0, 0.0)])
    assert -math.pi <= w.robot_theta[0] < -math.pi + 0.03
    assert math.pi - 0.03 < w.robot_theta[1] < math.pi
    theta = wrap_angle(np.array([math.pi, -math.pi, -1e-20, 3 * math.pi, 7.0]))
    assert np.all((theta >= -math.pi) & (theta < math.pi))
    assert theta[0] == -math.pi
    assert theta[1] == -math.pi


def test_walls_clip_position():
    w = make_world(n_robots=4)
    park_all(w)
    c, r = w.config, w.config.robot_radius
    w.robot_x[:] = [c.arena_width - r - 0.001, r + 0.001, 10.0, 10.0]
    w.robot_y[:] = [10.0, 10.0, c.arena_height - r - 0.001, r + 0.001]
    w.robot_theta[:] = [0.0, -math.pi, math.pi / 2, -math.pi / 2]
    for step in range(20):
        w.apply(step, [Command(step, linear=1.0) for _ in range(4)])
    assert w.robot_x[0] == c.arena_width - r
    assert w.robot_x[1] == r
    assert w.robot_y[2] == c.arena_height - r
    assert w.robot_y[3] == r


def test_non_finite_velocity_is_zero_and_none_is_idle_with_events():
    w = make_world()
    park_all(w)
    before = (w.robot_x.copy(), w.robot_y.copy(), w.robot_theta.copy())
    ev = w.apply(0, [Command(0, math.nan, math.inf), None, Command(0, -math.inf, math.nan)])
    assert [(e.kind, e.robot) for e in ev] == [(ROBOT_MISSING, 1)]
    for a, b in zip(before, (w.robot_x, w.robot_y, w.robot_theta), strict=True):
        assert np.array_equal(a, b)
    assert w.apply(1, [None, None, Command(1)]) == [WorldEvent(1, ROBOT_MISSING, robot=0)]
    ev = w.apply(2, [Command(2), Command(2), Command(2)])
    assert [(e.kind, e.robot) for e in ev] == [(ROBOT_REJOINED, 0), (ROBOT_REJOINED, 1)]


def test_missing_robot_ignores_action_and_keeps_carrying():
    w = make_world()
    park_all(w)
    w.target_x[0], w.target_y[0] = w.robot_x[0] + 0.1, w.robot_y[0]
    w.apply(0, with_cmd(w, 0, action=ACTION_PICK, target_id=0))
    ev = w.apply(1, [None, Command(1), Command(1)])
    assert [e.kind for e in ev] == [ROBOT_MISSING]
    assert w.carrying[0] == 0
    assert w.target_status[0] == CARRIED


def test_wrong_number_of_commands():
    w = make_world()
    with pytest.raises(ValueError, match="expected 3 commands"):
        w.apply(0, idle(w)[:2])


# ------------------------------------------------------------------ sensing


def test_observation_sorted_nearest_first_ties_by_id_only_free_in_range():
    w = make_world(n_robots=3, target_counts=(2, 2, 1, 1))
    park_all(w)
    x, y = w.robot_x[0], w.robot_y[0]
    rng = w.config.sensing_range
    # ids: 0,1 red; 2,3 green; 4 yellow; 5 blue
    w.target_x[:] = [x + 1.0, x - 1.0, x, x + rng, x + rng + 1e-9, x + 0.5]
    w.target_y[:] = [y, y, y + 1.0, y, y, y]
    w.target_status[5] = CARRIED  # pretend robot 2 carries it
    w.target_carrier[5] = 2
    w.carrying[2] = 5
    w.robot_x[1] = x + 1.5  # robot 1 within range of robot 0, robot 2 not
    obs = w.observations(7, 3)
    o = obs[0]
    assert (o.step, o.knowledge_expected) == (7, 3)
    assert o.target_ids == [0, 1, 2, 3]
    assert o.target_colours == [RED, RED, GREEN, GREEN]
    assert o.target_xy == [x + 1.0, y, x - 1.0, y, x, y + 1.0, x + rng, y]
    assert o.robot_xy == [x + 1.5, y]
    assert (o.carrying, o.carrying_colour) == (NO_TARGET, NO_COLOUR)
    assert (obs[2].carrying, obs[2].carrying_colour) == (5, BLUE)
    assert all(type(v) is float for v in o.target_xy + o.robot_xy + [o.x, o.y, o.theta])
    assert all(type(v) is int for v in o.target_ids + o.target_colours + [o.carrying])


# ------------------------------------------------------------- pick and drop


def test_pick_within_reach_only():
    w = make_world()
    park_all(w)
    x, y = w.robot_x[0], w.robot_y[0]
    reach = w.config.reach
    w.target_x[0], w.target_y[0] = x + reach * 1.0001, y
    assert w.apply(0, with_cmd(w, 0, action=ACTION_PICK, target_id=0)) == []
    assert w.carrying[0] == NO_TARGET
    assert w.target_status[0] == FREE
    w.target_x[0] = w.robot_x[0] + reach * 0.999
    ev = w.apply(1, with_cmd(w, 0, step=1, action=ACTION_PICK, target_id=0))
    assert [(e.kind, e.robot, e.target, e.colour) for e in ev] == [(PICKUP, 0, 0, RED)]
    assert w.carrying[0] == 0
    assert w.target_status[0] == CARRIED
    assert w.target_carrier[0] == 0
    # the carried target is no longer visible to anyone
    assert all(0 not in o.target_ids for o in w.observations(2, 0))


def test_contested_pick_lowest_index_wins():
    w = make_world(n_robots=4)
    park_all(w)
    w.robot_x[[1, 3]] = 10.0
    w.robot_y[[1, 3]] = 10.0
    w.target_x[2], w.target_y[2] = 10.1, 10.0
    w._contacts = w._contact_keys()
    cmds = idle(w)
    cmds[3] = Command(0, action=ACTION_PICK, target_id=2)
    cmds[1] = Command(0, action=ACTION_PICK, target_id=2)
    ev = w.apply(0, cmds)
    assert [(e.kind, e.robot, e.target) for e in ev] == [(PICKUP, 1, 2)]
    assert w.carrying.tolist() == [-1, 2, -1, -1]
    # robot 3 cannot take it from robot 1 later either
    cmds = idle(w, 1)
    cmds[3] = Command(1, action=ACTION_PICK, target_id=2)
    assert w.apply(1, cmds) == []
    assert w.carrying[3] == NO_TARGET


def test_pick_ignored_while_carrying_or_bad_id():
    w = make_world()
    park_all(w)
    w.target_x[[0, 1]] = w.robot_x[0]
    w.target_y[[0, 1]] = w.robot_y[0]
    w.apply(0, with_cmd(w, 0, action=ACTION_PICK, target_id=0))
    assert w.apply(1, with_cmd(w, 0, step=1, action=ACTION_PICK, target_id=1)) == []
    assert w.carrying[0] == 0
    assert w.target_status[1] == FREE
    for bad in (-1, w.n_targets, 10**12):
        assert w.apply(2, with_cmd(w, 1, step=2, action=ACTION_PICK, target_id=bad)) == []


def test_drop_outside_zone_frees_target_where_the_robot_is():
    w = make_world()
    park_all(w)
    w.target_x[4], w.target_y[4] = w.robot_x[0], w.robot_y[0]
    w.apply(0, with_cmd(w, 0, action=ACTION_PICK, target_id=4))
    for s in range(1, 30):  # carry it along
        w.apply(s, with_cmd(w, 0, step=s, linear=1.0))
    assert (w.target_x[4], w.target_y[4]) == (w.robot_x[0], w.robot_y[0])
    ev = w.apply(30, with_cmd(w, 0, step=30, action=ACTION_DROP, linear=1.0))
    assert [(e.kind, e.robot, e.target, e.colour) for e in ev] == [(DROP, 0, 4, YELLOW)]
    assert w.target_status[4] == FREE
    assert w.carrying[0] == NO_TARGET
    assert w.target_x[4] < w.robot_x[0]  # dropped before the robot moved on
    assert 4 in w.observations(31, 0)[0].target_ids
    assert w.delivered_counts() == [0, 0, 0, 0]


def test_drop_in_wrong_zone_is_not_a_delivery():
    w = make_world()
    park_all(w)
    gx, gy = w.config.zone_centre(GREEN)
    w.robot_x[0], w.robot_y[0] = gx, gy
    w.target_x[0], w.target_y[0] = gx, gy  # red target in the green zone
    w.apply(0, with_cmd(w, 0, action=ACTION_PICK, target_id=0))
    ev = w.apply(1, with_cmd(w, 0, step=1, action=ACTION_DROP))
    assert [e.kind for e in ev] == [DROP]
    assert w.delivered_counts() == [0, 0, 0, 0]


def test_delivery_in_own_zone_exactly_once():
    w = make_world()
    park_all(w)
    t = 2  # green
    w.target_x[t], w.target_y[t] = w.robot_x[0], w.robot_y[0]
    w.apply(0, with_cmd(w, 0, action=ACTION_PICK, target_id=t))
    gx, gy = w.config.zone_centre(GREEN)
    w.robot_x[0], w.robot_y[0] = gx, gy
    w.robot_x[1], w.robot_y[1] = gx, gy + 0.05  # a robot next to the delivered target
    ev = w.apply(1, with_cmd(w, 0, step=1, action=ACTION_DROP))
    assert [(e.kind, e.robot, e.target, e.colour) for e in ev if e.kind != COLLISION] == [
        (DELIVERY, 0, t, GREEN)
    ]
    assert w.target_status[t] == DELIVERED
    assert w.delivered_counts() == [0, 1, 0, 0]
    assert w.n_delivered == 1
    assert not w.all_delivered()
    # gone: not visible, not pickable, a second drop does nothing
    assert all(t not in o.target_ids for o in w.observations(2, 0))
    cmds = idle(w, 2)
    cmds[0] = Command(2, action=ACTION_DROP)
    cmds[1] = Command(2, action=ACTION_PICK, target_id=t)
    assert [e for e in w.apply(2, cmds) if e.kind != COLLISION] == []
    assert w.delivered_counts() == [0, 1, 0, 0]
    assert w.carrying[1] == NO_TARGET


def test_drop_then_pick_by_another_robot_in_the_same_step():
    w = make_world()
    park_all(w)
    w.robot_x[1], w.robot_y[1] = w.robot_x[0] + 0.2, w.robot_y[0]
    w.target_x[0], w.target_y[0] = w.robot_x[0], w.robot_y[0]
    w.apply(0, with_cmd(w, 0, action=ACTION_PICK, target_id=0))
    cmds = idle(w, 1)
    cmds[0] = Command(1, action=ACTION_DROP)
    cmds[1] = Command(1, action=ACTION_PICK, target_id=0)
    ev = w.apply(1, cmds)
    assert [(e.kind, e.robot) for e in ev] == [(DROP, 0), (PICKUP, 1)]
    assert w.carrying.tolist() == [-1, 0, -1]
    assert w.target_carrier[0] == 1


def test_all_delivered():
    w = make_world(n_robots=1, target_counts=(0, 0, 0, 1))
    t = 0
    w.robot_x[0], w.robot_y[0] = w.target_x[t], w.target_y[t]
    w.apply(0, [Command(0, action=ACTION_PICK, target_id=t)])
    w.robot_x[0], w.robot_y[0] = w.config.zone_centre(BLUE)
    assert not w.all_delivered()
    w.apply(1, [Command(1, action=ACTION_DROP)])
    assert w.all_delivered()
    assert w.delivered_counts() == [0, 0, 0, 1]


# --------------------------------------------------------------- collisions


def test_collision_reported_once_per_contact():
    w = make_world(n_robots=3)
    park_all(w)
    w.robot_x[:] = [10.0, 10.5, 14.0]
    w.robot_theta[:] = [0.0, math.pi - 1e-12, 0.0]  # 0 and 1 approach head on
    w._contacts = w._contact_keys()
    kinds = []
    for s in range(60):
        ev = w.apply(s, [Command(s, linear=1.0), Command(s, linear=1.0), Command(s)])
        kinds += [(s, e.kind, e.robot, e.other) for e in ev]
    # gap 0.5 - 0.3 = 0.2 m closes at 2 cm per step: contact from step 9 on; they pass through
    assert [k[1:] for k in kinds] == [(COLLISION, 0, 1)]
    assert kinds[0][0] in (9, 10)
    assert w.robot_x[0] > w.robot_x[1]  # not blocked: they passed through each other


def test_collision_again_after_separating_and_initial_overlap_silent():
    w = make_world(n_robots=2)
    park_all(w)
    w.robot_x[:] = [10.0, 10.1]
    w._contacts = w._contact_keys()  # as at construction: already in contact
    assert w.apply(0, idle(w)) == []
    w.robot_x[1] = 12.0
    assert w.apply(1, idle(w, 1)) == []
    w.robot_x[1] = 10.2
    ev = w.apply(2, idle(w, 2))
    assert [(e.kind, e.robot, e.other) for e in ev] == [(COLLISION, 0, 1)]


def test_state_snapshot():
    w = make_world()
    s = w.state(300)
    assert s.step == 300
    assert s.robot_pose[:3] == [w.robot_x[0], w.robot_y[0], w.robot_theta[0]]
    assert len(s.robot_pose) == 9
    assert len(s.target_xy) == 16
    assert s.carrying == [-1, -1, -1]
    assert s.target_status == [0] * 8
    assert s.target_colours == [0, 0, 1, 1, 2, 2, 3, 3]
    assert s.delivered == [0, 0, 0, 0]


def test_events_ordered_by_phase_then_robot_index():
    w = make_world(n_robots=4, target_counts=(2, 2, 2, 2))
    park_all(w)
    # robots 1 and 3 carry targets 0 and 1; robots 0 and 2 stand on free targets 4 and 6
    for i, t in ((1, 0), (3, 1)):
        w.target_x[t], w.target_y[t] = w.robot_x[i], w.robot_y[i]
    for i, t in ((0, 4), (2, 6)):
        w.target_x[t], w.target_y[t] = w.robot_x[i], w.robot_y[i]
    cmds = idle(w)
    cmds[3] = Command(0, action=ACTION_PICK, target_id=1)
    cmds[1] = Command(0, action=ACTION_PICK, target_id=0)
    w.apply(0, cmds)
    w.robot_x[1], w.robot_y[1] = w.config.zone_centre(RED)  # robot 1 delivers, 3 drops
    cmds = [Command(1, action=ACTION_PICK, target_id=t) for t in (4, 0, 6, 0)]
    cmds[1] = Command(1, action=ACTION_DROP)
    cmds[3] = Command(1, action=ACTION_DROP)
    ev = w.apply(1, cmds)
    assert [(e.kind, e.robot) for e in ev] == [
        (DELIVERY, 1), (DROP, 3), (PICKUP, 0), (PICKUP, 2),
    ]


def test_wrap_angle_just_below_minus_pi():
    theta = wrap_angle(np.array([np.nextafter(-math.pi, -np.inf)]))
    assert -math.pi <= theta[0] < math.pi


# ------------------------------------------------------------------ obstacles


def test_obstacle_walls_stop_a_robot_at_its_body_radius():
    from ephem_core.arena import OBSTACLE_THICKNESS
    from ephem_core.config.world import WorldConfig

    cfg = WorldConfig(obstacles=True, n_robots=2, target_counts=(0, 0, 0, 0))
    w = World(cfg, np.random.default_rng(0))
    x0, y0, x1, y1 = cfg.arena.obstacles[13]  # a 4 m wall, nearly along x
    mid_x, mid_y = (x0 + x1) / 2, (y0 + y1) / 2
    w.robot_x[:] = [mid_x, 10.0]
    w.robot_y[:] = [mid_y + 1.0, 10.0]
    w.robot_theta[:] = [-math.pi / 2, 0.0]  # straight at the wall
    for k in range(40):
        w.apply(k, [Command(k, linear=cfg.max_speed), Command(k)])
    gap = cfg.robot_radius + OBSTACLE_THICKNESS / 2
    assert w.robot_y[0] > mid_y + 0.98 * gap
    assert w.robot_y[0] < mid_y + gap + 0.07
    assert w.robot_x[1] == 10.0
    assert len(cfg.arena.obstacles) == 16
