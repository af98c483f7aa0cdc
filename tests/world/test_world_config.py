"""WorldConfig: defaults, zone geometry, and validation errors that name the key."""

import math

import pytest

from ephem_core.errors import ConfigError
from ephem_core.messages import BLUE, GREEN, RED, YELLOW
from ephem_core.config.params import build
from ephem_core.config.world import WorldConfig


def from_dict(data, prefix="world", n_robots=50):
    return build(WorldConfig, data, prefix, n_robots=n_robots)


def test_defaults_are_the_documented_ones():
    # The reference's values (KTBT-MECHANISMS.md section 6, 1 u = 1 cm); docs/parameters.md is generated
    # from the same fields.
    c = WorldConfig()
    assert (c.arena_width, c.arena_height, c.zone_size, c.zone_margin, c.spawn_size) == (79.6, 79.6, 10.0, 6.8, 40.0)
    assert (c.dt, c.max_speed, c.max_turn) == (0.02, 3.0, pytest.approx(math.radians(200)))
    assert (c.robot_radius, c.sensing_range, c.robot_sensing_range, c.reach) == (0.33, 0.7, 1.5, 0.7)
    assert c.zone_centre(RED) == pytest.approx((11.8, 11.8))
    assert c.zone_centre(YELLOW) == pytest.approx((67.8, 67.8))
    assert c.spawn_bounds() == pytest.approx((19.8, 19.8, 59.8, 59.8))
    assert not c.obstacles
    assert c.target_counts == (25, 25, 25, 25)
    assert c.n_targets == 100
    assert (c.n_robots, c.state_period) == (50, 100)


def test_zones_sit_at_their_corners():
    c = WorldConfig(arena_width=20.0, arena_height=10.0, zone_size=2.0, zone_margin=0.0)
    assert c.zone_bounds(RED) == (0.0, 0.0, 2.0, 2.0)
    assert c.zone_bounds(GREEN) == (18.0, 0.0, 20.0, 2.0)
    assert c.zone_bounds(YELLOW) == (18.0, 8.0, 20.0, 10.0)
    assert c.zone_bounds(BLUE) == (0.0, 8.0, 2.0, 10.0)
    assert c.zone_centre(RED) == (1.0, 1.0)
    assert c.zone_centre(GREEN) == (19.0, 1.0)
    assert c.zone_centre(YELLOW) == (19.0, 9.0)
    assert c.zone_centre(BLUE) == (1.0, 9.0)
    assert c.in_zone(RED, 2.0, 2.0)
    assert not c.in_zone(RED, 2.0001, 1.0)
    assert c.in_zone(YELLOW, 20.0, 10.0)
    assert not c.in_zone(YELLOW, 17.9, 9.0)
    assert c.free_area == pytest.approx(200.0 - 16.0)
    with pytest.raises(ValueError, match="unknown colour 4"):
        c.zone_bounds(4)


def test_zones_agree_with_the_brains_arena_geometry():
    c = WorldConfig(arena_width=17.0, arena_height=12.0, zone_size=2.5, zone_margin=1.0)
    arena = c.arena
    for colour in (RED, GREEN, YELLOW, BLUE):
        assert arena.zone_bounds(colour) == c.zone_bounds(colour)
        assert arena.zone_centre(colour) == c.zone_centre(colour)


def test_zone_centre_is_inside_its_zone_and_no_other():
    c = WorldConfig()
    for colour in (RED, GREEN, YELLOW, BLUE):
        x, y = c.zone_centre(colour)
        inside = [k for k in (RED, GREEN, YELLOW, BLUE) if c.in_zone(k, x, y)]
        assert inside == [colour]


def test_from_dict_round_trip_and_int_for_float():
    c = from_dict({"arena_width": 50, "target_counts": [1, 2, 3, 4]}, n_robots=7)
    assert c.arena_width == 50.0
    assert isinstance(c.arena_width, float)
    assert c.target_counts == (1, 2, 3, 4)
    assert c.n_targets == 10
    assert c.n_robots == 7
    data = c.to_dict()
    assert data.pop("n_robots") == 7
    assert from_dict(data, n_robots=7) == c
    assert from_dict({}) == WorldConfig()


@pytest.mark.parametrize(
    ("data", "key", "fragment"),
    [
        ({"sensing_range": -1}, "world.sensing_range", "must be > 0, got -1"),
        ({"reach": 0}, "world.reach", "must be > 0"),
        ({"dt": math.nan}, "world.dt", "finite"),
        ({"max_speed": "fast"}, "world.max_speed", "must be a number"),
        ({"max_turn": True}, "world.max_turn", "must be a number"),
        ({"n_robots": 7}, "world.n_robots", "follows trial.robots"),
        ({"state_period": -3}, "world.state_period", "must be >= 1"),
        ({"state_period": 2.0}, "world.state_period", "must be an integer"),
        ({"speed": 1.0}, "world.speed", "unknown parameter"),
        ({"sensing_rnage": 1.0}, "world.sensing_rnage", "did you mean 'sensing_range'?"),
        ({"target_counts": [1, 2, 3]}, "world.target_counts", "4 integers"),
        ({"target_counts": [1, 2, -3, 4]}, "world.target_counts[2]", ">= 0"),
        ({"target_counts": [1, 2, 3.0, 4]}, "world.target_counts[2]", "integer"),
        ({"zone_size": 11, "arena_width": 20, "arena_height": 30}, "world.zone_size", "overlap"),
        ({"zone_size": 0.1}, "world.zone_size", "robot_radius"),
        ({"dt": 1e300}, "world.dt", "must be <= 1"),
        ({"dt": 1e7}, "world.dt", "must be <= 1"),
        ({"dt": 1e-12}, "world.dt", "must be >= 0.0001"),
        ({"dt": 0.9}, "world.dt", "pass a target"),
        ({"reach": math.inf}, "world.reach", "finite"),
    ],
)
def test_validation_names_the_key(data, key, fragment):
    with pytest.raises(ConfigError) as err:
        from_dict(data)
    message = str(err.value)
    assert message.startswith(key + ":"), message
    assert fragment in message


def test_prefix_and_non_mapping():
    with pytest.raises(ConfigError, match=r"^exp\.world\.reach: "):
        from_dict({"reach": -2}, prefix="exp.world")
    with pytest.raises(ConfigError, match=r"^exp: world\.zone_size: zones overlap"):
        from_dict({"zone_size": 34}, prefix="exp: world")
    with pytest.raises(ConfigError, match=r"^world: must be a mapping"):
        from_dict([1, 2])
    with pytest.raises(ConfigError, match=r"^world\.n_robots: 20000 robots"):
        WorldConfig(n_robots=20000)


def test_touching_zones_allowed_and_direct_construction_validated():
    c = WorldConfig(arena_width=6.0, arena_height=8.0, zone_size=3.0, zone_margin=0.0, n_robots=5)
    assert c.zone_bounds(RED)[2] == c.zone_bounds(GREEN)[0] == 3.0
    with pytest.raises(ConfigError, match=r"^world\.robot_radius: must be > 0"):
        WorldConfig(robot_radius=-0.1)


def test_robot_capacity_boundary():
    # 0.5 * free area / (pi r^2) robots fit; one more does not.
    c = WorldConfig()
    fit = math.floor(0.5 * c.free_area / (math.pi * c.robot_radius**2))
    WorldConfig(n_robots=fit)
    with pytest.raises(ConfigError, match="n_robots"):
        WorldConfig(n_robots=fit + 1)
