"""Trial specs: an experiment file's settings plus the validated world.

The generic part (YAML merging, conditions, robots, seeds, brain settings)
is :mod:`ephem_core.config.experiment`, shared with the agent processes; this
module adds the world's configuration and the checks that relate the
brain to the world.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ephem_core.arena import ArenaGeometry
from ephem_core.errors import ConfigError
from ephem_core.config.experiment import ExperimentFile, TrialSettings, load_experiment_file

from ephem_core.config.world import WorldConfig


@dataclass(frozen=True)
class TrialSpec:
    """Everything that defines one trial; with the seed it fixes the trial bit for bit."""

    settings: TrialSettings
    world: WorldConfig

    experiment = property(lambda self: self.settings.experiment)
    condition = property(lambda self: self.settings.condition)
    trial = property(lambda self: self.settings.trial)
    seed = property(lambda self: self.settings.seed)
    iterations = property(lambda self: self.settings.iterations)
    kinds = property(lambda self: self.settings.kinds)
    brain = property(lambda self: self.settings.brain)
    arena = property(lambda self: self.settings.arena)
    robot_names = property(lambda self: self.settings.robot_names)

    name = property(lambda self: self.settings.name)

    def to_dict(self) -> dict[str, Any]:
        """The bag metadata of this trial; identical to what the ROS recorder stores."""
        return self.settings.to_dict()

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrialSpec:
        return trial_spec(TrialSettings.from_dict(data), "trial metadata")


def trial_spec(settings: TrialSettings, source: str) -> TrialSpec:
    """Add the validated world to a trial's settings."""
    prefix = f"{source}: {settings.condition}"
    values = dict(settings.world_values)
    values["n_robots"] = len(settings.kinds)
    world = WorldConfig.from_dict(values, prefix=f"{prefix}: world")
    brain = settings.brain
    if brain.pick_reach >= world.reach:
        raise ConfigError(f"{prefix}: brain.pick_reach ({brain.pick_reach}) must be < world.reach ({world.reach})")
    if brain.deliver_radius >= world.zone_size / 2:
        raise ConfigError(
            f"{prefix}: brain.deliver_radius ({brain.deliver_radius}) must be < world.zone_size / 2 "
            f"({world.zone_size / 2})"
        )
    if settings.arena != ArenaGeometry(world.arena_width, world.arena_height, world.zone_size):
        raise ConfigError(f"{prefix}: arena geometry disagrees between brain and world")  # pragma: no cover
    return TrialSpec(settings, world)


@dataclass(frozen=True)
class Experiment:
    file: ExperimentFile

    @property
    def name(self) -> str:
        return self.file.name

    @property
    def path(self) -> Path:
        return self.file.path

    def condition_names(self) -> list[str]:
        return self.file.condition_names()

    def trials(self, condition: str) -> int:
        return self.file.trials(condition)

    def spec(self, condition: str, trial: int, iterations: int | None = None) -> TrialSpec:
        """The trial spec of ``condition``'s trial ``trial`` (0-based)."""
        return trial_spec(self.file.trial_settings(condition, trial, iterations), self.path.name)

    def all_specs(self, conditions: list[str] | None = None, trials: int | None = None,
                  iterations: int | None = None) -> list[TrialSpec]:
        names = conditions or self.condition_names()
        return [
            self.spec(name, t, iterations)
            for name in names
            for t in range(trials if trials is not None else self.trials(name))
        ]


def load_experiment(path: str | Path) -> Experiment:
    """Read and validate an experiment file, world included, for every condition."""
    experiment = Experiment(load_experiment_file(path))
    for name in experiment.condition_names():
        experiment.spec(name, 0)
    return experiment
