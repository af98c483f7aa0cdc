"""The ``trial:`` section, and :class:`TrialSpec`: one fully resolved trial.

A :class:`TrialSpec` is everything that defines a trial: with its seed it
fixes the trial bit for bit. Its :meth:`TrialSpec.to_dict` is the effective
configuration (every parameter, defaults included) that a bag stores as
``ephem.spec``; :meth:`TrialSpec.from_dict` reads it back, validated.

Trial ``t`` of every condition uses seed ``base_seed + t``: conditions share
initial layouts (common random numbers), which sharpens comparisons between
them. Robots are numbered by kind in a fixed order (all I robots, then M, R,
G, Y, B), so robot indices never depend on the order of YAML keys.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

from ephem_core.arena import ArenaGeometry
from ephem_core.config.brain import BrainConfig
from ephem_core.config.params import build, check_fields, check_value, did_you_mean, param, parameters, settable
from ephem_core.config.world import WorldConfig
from ephem_core.domain import KINDS
from ephem_core.errors import ConfigError

__all__ = ["MAX_ITERATIONS", "TrialConfig", "TrialSpec", "brain_config", "robots_text", "trial_config", "world_config"]

MAX_SEED = 2**63 - 1
MAX_ITERATIONS = 1_000_000_000


@dataclass(frozen=True, slots=True)
class TrialConfig:
    """How long a condition's trials run, with which robots, how many of them, from which seed."""

    iterations: int = param(20000, "iterations", "length of one trial (the most, with stop_at_delivered)", low=1,
                            high=MAX_ITERATIONS)
    stop_at_delivered: float | None = param(
        None, "%", "KT-BT's Target % Stop: the trial ends at the first multiple of 100 iterations at which this "
        "percentage of the targets is delivered (null: it runs all iterations)", low=0, low_open=True, high=100)
    robots: tuple[int, int, int, int, int, int] = param(
        (45, 5, 0, 0, 0, 0), "robots", "robots of each kind, written {I: 45, M: 5}: I know no colour, M every "
        "colour, R, G, Y, B their own colour only", low=0, high=100_000)
    trials: int = param(10, "trials", "trials per condition (sweep)", low=1, high=100_000)
    base_seed: int = param(1, "", "trial t of every condition has seed base_seed + t", low=0, high=MAX_SEED)

    def __post_init__(self) -> None:
        check_fields(self, "trial")
        if not sum(self.robots):
            raise ConfigError("trial.robots: needs at least one robot")

    @property
    def kinds(self) -> tuple[str, ...]:
        """The kind of robot_0, robot_1, ..."""
        return tuple(kind for kind, count in zip(KINDS, self.robots, strict=True) for _ in range(count))


def robots_text(counts: tuple[int, ...]) -> str:
    """``{I: 45, M: 5}``: the YAML form of a robots tuple, kinds with no robot left out."""
    return "{" + ", ".join(f"{kind}: {n}" for kind, n in zip(KINDS, counts, strict=True) if n) + "}"


def robot_counts(robots: Any, name: str) -> list[Any]:
    """A ``{I: 45, M: 5}`` mapping as counts in KINDS order (the values unchecked)."""
    if not isinstance(robots, Mapping):
        raise ConfigError(f"{name}: must be a mapping of kind to count, e.g. {{I: 45, M: 5}}")
    for kind in robots:
        if kind not in KINDS:
            raise ConfigError(f"{name}.{kind}: unknown robot kind{did_you_mean(str(kind), KINDS)} "
                              f"(known: {', '.join(KINDS)})")
    for kind, count in robots.items():
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise ConfigError(f"{name}.{kind}: must be an integer >= 0, got {count!r}")
    return [robots.get(kind, 0) for kind in KINDS]


def trial_config(values: Any, prefix: str) -> TrialConfig:
    """The ``trial:`` section (``prefix`` names it in messages)."""
    if isinstance(values, Mapping) and "robots" in values:
        values = {**values, "robots": robot_counts(values["robots"], f"{prefix}.robots")}
    return build(TrialConfig, values, prefix)


def world_config(values: Any, n_robots: int, prefix: str) -> WorldConfig:
    """The ``world:`` section of a trial with ``n_robots`` robots."""
    return build(WorldConfig, values, prefix, n_robots=n_robots)


def brain_config(values: Any, world: WorldConfig, prefix: str) -> BrainConfig:
    """The ``brain:`` section; the brain drives at the world's speed and turn limits."""
    return build(BrainConfig, values, prefix, cruise_speed=world.max_speed, max_turn=world.max_turn, dt=world.dt)


@dataclass(frozen=True)
class TrialSpec:
    """Everything that defines one trial; with the seed it fixes the trial bit for bit."""

    experiment: str
    condition: str
    trial: int  # 0-based index within the condition
    seed: int
    iterations: int
    kinds: tuple[str, ...]  # kind of robot_0, robot_1, ...
    world: WorldConfig
    brain: BrainConfig
    stop_at_delivered: float | None = None  # TrialConfig.stop_at_delivered

    def __post_init__(self) -> None:
        world, brain = self.world, self.brain
        if world.n_robots != len(self.kinds):
            raise ConfigError(f"world.n_robots ({world.n_robots}) must equal the number of robots ({len(self.kinds)})")
        if (brain.cruise_speed, brain.max_turn, brain.dt) != (world.max_speed, world.max_turn, world.dt):
            raise ConfigError("brain.cruise_speed, brain.max_turn and brain.dt must equal world.max_speed, "
                              "world.max_turn and world.dt")
        if brain.pick_reach >= world.reach:
            raise ConfigError(f"brain.pick_reach ({brain.pick_reach:g}) must be < world.reach ({world.reach:g})")
        if brain.deliver_radius >= world.zone_size / 2:
            raise ConfigError(f"brain.deliver_radius ({brain.deliver_radius:g}) must be < world.zone_size / 2 "
                              f"({world.zone_size / 2:g})")

    @property
    def robot_names(self) -> list[str]:
        return [f"robot_{i}" for i in range(len(self.kinds))]

    @property
    def name(self) -> str:
        """The trial's name, e.g. ``T1K_trial03``: its bag's folder name."""
        return f"{self.condition}_trial{self.trial:02d}"

    @property
    def arena(self) -> ArenaGeometry:
        return self.world.arena

    def to_dict(self) -> dict[str, Any]:
        """The effective configuration as plain data (bag metadata); :meth:`from_dict` inverts it."""
        return {
            "experiment": self.experiment,
            "condition": self.condition,
            "trial": self.trial,
            "seed": self.seed,
            "iterations": self.iterations,
            "kinds": "".join(self.kinds),
            "world": self.world.to_dict(),
            "brain": asdict(self.brain),  # derived fields (sharing, cruise_speed, max_turn) too, for readers
            "stop_at_delivered": self.stop_at_delivered,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "trial metadata") -> TrialSpec:
        """A spec from :meth:`to_dict`'s data, validated like a file; ConfigError names what is wrong."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"{source}: must be a mapping, got {type(data).__name__}")
        try:
            kinds = tuple(str(data["kinds"]))
            for kind in kinds:
                if kind not in KINDS:
                    raise ConfigError(f"{source}: kinds: unknown robot kind {kind!r}")
            # Derived fields are recomputed (and so checked). Bags written before
            # the effective config was stored hold the world section as written:
            # the model's defaults fill in the rest.
            world_values = _parameters_only(WorldConfig, data["world"])
            brain_values = _parameters_only(BrainConfig, data["brain"])
            if data["brain"].get("sharing") is False:  # bags from before learning_mode
                brain_values.setdefault("learning_mode", "none")
            world = world_config(world_values, len(kinds), f"{source}: world")
            brain = brain_config(brain_values, world, f"{source}: brain")
            fields = {name: data[name] for name in ("trial", "seed", "iterations")}
            for name, value in fields.items():
                if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                    raise ConfigError(f"{source}: {name}: must be an integer >= 0, got {value!r}")
            stop = check_value(settable(TrialConfig)["stop_at_delivered"], data.get("stop_at_delivered"),
                               f"{source}: stop_at_delivered")
            return cls(str(data["experiment"]), str(data["condition"]), fields["trial"], fields["seed"],
                       fields["iterations"], kinds, world, brain, stop)
        except (KeyError, TypeError, ValueError) as error:
            raise ConfigError(f"{source}: missing or bad field ({error})") from None


def _parameters_only(cls: type, values: Any) -> dict[str, Any]:
    derived = {p.name for p in parameters(cls) if p.spec.derived_from}
    return {k: v for k, v in dict(values).items() if k not in derived}

