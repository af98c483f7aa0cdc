"""One trial seed drives every random draw of a trial.

``trial_seeds(s, n)`` spawns ``1 + n`` children of
``numpy.random.SeedSequence(s)``:

* child 0 seeds the world's ``numpy.random.Generator`` (PCG64), which places
  targets and robots (see ephem_world.world.World for the order);
* child ``1 + i`` gives robot ``i`` one 64-bit integer seed,
  ``child.generate_state(1, dtype=uint64)[0]``, which the brain turns into its
  own generator.

Spawned children are statistically independent streams, and child ``i`` does
not depend on how many robots there are, so adding robots never changes the
seeds of the first ones nor the world's generator. The trial seed is what a
bag stores; everything else is derived from it.
"""

from __future__ import annotations

import numpy as np


def trial_seeds(trial_seed: int, n_robots: int) -> tuple[np.random.Generator, list[int]]:
    """Return the world's generator and one 64-bit seed (a Python int) per robot.

    Raises ValueError for a negative or non-integer seed or robot count.
    """
    if isinstance(trial_seed, bool) or not isinstance(trial_seed, (int, np.integer)):
        raise ValueError(f"trial seed must be an integer, got {trial_seed!r}")
    if trial_seed < 0:
        raise ValueError(f"trial seed must be >= 0, got {trial_seed}")
    if isinstance(n_robots, bool) or not isinstance(n_robots, (int, np.integer)) or n_robots < 0:
        raise ValueError(f"n_robots must be an integer >= 0, got {n_robots!r}")
    children = np.random.SeedSequence(int(trial_seed)).spawn(1 + int(n_robots))
    world_rng = np.random.Generator(np.random.PCG64(children[0]))
    robot_seeds = [int(c.generate_state(1, dtype=np.uint64)[0]) for c in children[1:]]
    return world_rng, robot_seeds


def robot_seeds(trial_seed: int, n_robots: int) -> list[int]:
    """The robots' seeds alone (what an agent process needs)."""
    return trial_seeds(trial_seed, n_robots)[1]
