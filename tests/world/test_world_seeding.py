"""trial_seeds: one trial seed derives the world's generator and every robot's seed."""

import numpy as np
import pytest

from ephem_core.seeding import trial_seeds


def test_same_seed_same_streams():
    rng_a, seeds_a = trial_seeds(42, 10)
    rng_b, seeds_b = trial_seeds(42, 10)
    assert seeds_a == seeds_b
    assert np.array_equal(rng_a.random(16), rng_b.random(16))


def test_robot_seeds_are_64_bit_python_ints_and_distinct():
    _, seeds = trial_seeds(7, 200)
    assert len(seeds) == 200
    assert len(set(seeds)) == 200
    assert all(type(s) is int and 0 <= s < 2**64 for s in seeds)


def test_different_trial_seeds_differ():
    rng_a, seeds_a = trial_seeds(1, 5)
    rng_b, seeds_b = trial_seeds(2, 5)
    assert not set(seeds_a) & set(seeds_b)
    assert not np.array_equal(rng_a.random(8), rng_b.random(8))


def test_adding_robots_keeps_earlier_streams():
    rng_a, seeds_a = trial_seeds(3, 5)
    rng_b, seeds_b = trial_seeds(3, 50)
    assert seeds_b[:5] == seeds_a
    assert np.array_equal(rng_a.random(8), rng_b.random(8))


def test_matches_documented_derivation():
    children = np.random.SeedSequence(9).spawn(3)
    rng, seeds = trial_seeds(9, 2)
    assert seeds == [int(c.generate_state(1, dtype=np.uint64)[0]) for c in children[1:]]
    expected = np.random.Generator(np.random.PCG64(children[0])).random(4)
    assert np.array_equal(rng.random(4), expected)


@pytest.mark.parametrize(("seed", "n", "message"), [(-1, 3, "trial seed must be >= 0"),
                                                     (1.5, 3, "trial seed must be an integer"),
                                                     (True, 3, "trial seed must be an integer"),
                                                     (1, -1, "n_robots must be an integer >= 0")])
def test_bad_arguments(seed, n, message):
    with pytest.raises(ValueError, match=message):
        trial_seeds(seed, n)
