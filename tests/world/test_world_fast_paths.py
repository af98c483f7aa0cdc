"""The world's cheap paths at small N give what the general neighbour search gives."""

import numpy as np
import pytest

from ephem_core.config.world import EARLIER_WORLD, WorldConfig
from ephem_core.messages import Command
from ephem_core.neighbours import query_radius
from ephem_world.world import World, _clip


def earlier_world(**changes):
    """The world these tests were written for (EARLIER_WORLD: a 20 m arena, corner zones), with changes."""
    return WorldConfig(**{**EARLIER_WORLD, **changes})


def reference_contacts(w: World) -> np.ndarray:
    """The contact keys as query_radius finds them (the code before the shared distance matrix)."""
    n = w.n_robots
    nb = query_radius(w.robot_x, w.robot_y, w.robot_x, w.robot_y, 2.0 * w.config.robot_radius, exclude_self=True)
    upper = nb.query < nb.item
    return np.sort(nb.query[upper] * n + nb.item[upper])


def reference_robots_seen(w: World):
    nb = query_radius(w.robot_x, w.robot_y, w.robot_x, w.robot_y, w.config.robot_sensing_range, exclude_self=True)
    return nb.offsets, np.column_stack((w.robot_x[nb.item], w.robot_y[nb.item])).ravel()


def crowded_world(n: int, seed: int) -> World:
    # A small arena, so that contacts are common.
    config = earlier_world(n_robots=n, target_counts=(5, 5, 5, 5), arena_width=4.0 + n / 10, arena_height=4.0 + n / 10,
                         zone_size=0.5, robot_sensing_range=1.5)
    return World(config, np.random.default_rng(seed))


@pytest.mark.parametrize("n", [2, 50, 100, 101, 200])  # 100: the last N of the shared matrix (BRUTE_MAX_PAIRS)
def test_contacts_and_sensed_robots_match_query_radius(n):
    w = crowded_world(n, n)
    rng = np.random.default_rng(n)
    contacts = 0
    for step in range(60):
        if step % 7 == 3:  # poses changed in place, as tests and tools do: the kept matrix must not be used
            w.robot_x[rng.integers(n)] = rng.uniform(0.5, w.config.arena_width - 0.5)
        batch = w.sense(step, 0)
        offsets, robot_xy = reference_robots_seen(w)
        assert np.array_equal(batch.robot_offsets, offsets)
        assert np.array_equal(batch.robot_xy, robot_xy)
        keys = w._contact_keys()
        assert np.array_equal(keys, reference_contacts(w))
        assert keys.dtype == np.int64
        contacts += keys.size
        w.apply(step, [Command(step, 0.5, float(rng.uniform(-1, 1))) for _ in range(n)])
    assert n == 2 or contacts > 0  # the crowd touches: the comparison saw contacts


def test_clip_is_numpy_clip_on_finite_values():
    rng = np.random.default_rng(0)
    values = np.concatenate((rng.uniform(-3, 3, 1000), [0.0, 1.0, -1.0, 2.5, -2.5, 1e-300, -1e-300, 3.0]))
    for low, high in ((0.0, 1.0), (-2.5, 2.5), (0.2, 19.8)):
        assert np.array_equal(_clip(values, low, high), np.clip(values, low, high))
    # The one difference, which motion cannot see (a zero speed moves nothing): the sign of a clipped zero.
    assert not np.signbit(_clip(np.array([-0.0]), 0.0, 1.0)[0])
    assert np.signbit(np.clip(np.array([-0.0]), 0.0, 1.0)[0])
