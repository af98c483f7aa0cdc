"""The world's half of one lockstep iteration, shared by the world node and the engine.

Both backends drive the world through this class, so what the world does in
a step, and what it publishes, cannot differ between them::

    observations = runner.begin(step, knowledge_expected)
    ...robots think...
    events, state = runner.end(step, commands)   # state every state_period steps, else None
"""

from __future__ import annotations

from collections.abc import Sequence

from ephem_core.batch import ObservationBatch
from ephem_core.messages import Command, Observation, WorldEvent, WorldState

from ephem_core.config.world import WorldConfig
from ephem_core.seeding import trial_seeds
from ephem_world.world import World


class WorldRunner:
    def __init__(self, config: WorldConfig, seed: int):
        world_rng, self.robot_seeds = trial_seeds(seed, config.n_robots)
        self.world = World(config, world_rng)
        self.state_period = config.state_period

    def begin(self, step: int, knowledge_expected: int) -> list[Observation]:
        return self.sense(step, knowledge_expected).observations()

    def sense(self, step: int, knowledge_expected: int) -> ObservationBatch:
        """The observations of ``begin`` as flat arrays, for the batch transport."""
        return self.world.sense(step, knowledge_expected)

    def end(self, step: int, commands: Sequence[Command | None]) -> tuple[list[WorldEvent], WorldState | None]:
        events = self.world.apply(step, commands)
        state = self.world.state(step) if step % self.state_period == 0 else None
        return events, state
