"""The world's half of one lockstep iteration, shared by the world node and the engine.

Both backends drive the world through this class, so what the world does in
a step, and what it publishes, cannot differ between them::

    observations = runner.begin(step, knowledge_expected)
    ...robots think...
    events, state = runner.end(step, commands)   # state every state_period steps and at the end, else None

The state of a trial's last step is published too (whatever its period), so
the viewer, the movie and the report all end on the same figures.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ephem_core.batch import ObservationBatch
from ephem_core.messages import Command, Observation, WorldEvent, WorldState

from ephem_core.config.world import WorldConfig
from ephem_core.seeding import trial_seeds
from ephem_world.world import World


class WorldRunner:
    def __init__(self, config: WorldConfig, seed: int, stop_at_delivered: float | None = None,
                 iterations: int | None = None):
        world_rng, self.robot_seeds = trial_seeds(seed, config.n_robots)
        self.world = World(config, world_rng)
        self.state_period = config.state_period
        self.last_step = None if iterations is None else iterations - 1  # its state is published, period or not
        # KT-BT's "Target % Stop": delivered targets that end the trial (None: never).
        self.stop_count = (None if stop_at_delivered is None
                           else math.ceil(stop_at_delivered / 100.0 * self.world.n_targets - 1e-9))

    def finished(self, step: int) -> bool:
        """Whether the trial ends after ``step`` by its stop condition.

        Checked at the end of every step that completes a multiple of 100
        iterations, so a stopped trial's length is a whole number of metric
        rows (its last row holds every delivery).
        """
        return (self.stop_count is not None and (step + 1) % 100 == 0
                and self.world.n_delivered >= self.stop_count)

    def begin(self, step: int, knowledge_expected: int) -> list[Observation]:
        return self.sense(step, knowledge_expected).observations()

    def sense(self, step: int, knowledge_expected: int) -> ObservationBatch:
        """The observations of ``begin`` as flat arrays, for the batch transport."""
        return self.world.sense(step, knowledge_expected)

    def end(self, step: int, commands: Sequence[Command | None]) -> tuple[list[WorldEvent], WorldState | None]:
        events = self.world.apply(step, commands)
        last = step == self.last_step or self.finished(step)
        state = self.world.state(step) if step % self.state_period == 0 or last else None
        return events, state
