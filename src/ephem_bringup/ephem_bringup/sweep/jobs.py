"""A sweep's plan: one typed job per trial still to run, and what running one gives back."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from pathlib import Path

from ephem_core.config import TrialSpec
from ephem_core import domain_ids

from ephem_bringup.sweep.layout import bag_path

# ROS domains of parallel trials: DOMAIN_BASE + slot by default (--domain-base).
DOMAIN_BASE = 10
MAX_DOMAIN = domain_ids.HIGHEST  # the project's one rule (ephem_core.domain_ids): 0..101


class Backend(str, Enum):
    """How a trial runs: world and robots in one process, or ROS 2 nodes over DDS."""

    INPROC = "inproc"
    ROS = "ros"


class Storage(str, Enum):
    """The rosbag2 storage plugin of the bags."""

    MCAP = "mcap"
    SQLITE3 = "sqlite3"


@dataclass(frozen=True)
class TrialJob:
    """Everything a worker (a pool process or a Dask worker) needs to run one trial."""

    spec: TrialSpec
    run_dir: Path  # as the client sees it; a Dask worker may not see it at all
    experiment: Path  # the experiment file, absolute (the ros backend's processes read it)
    backend: Backend = Backend.INPROC
    storage: Storage = Storage.MCAP
    domain_base: int = DOMAIN_BASE
    overrides: tuple[str, ...] = ()  # --set texts, which the ros backend's processes apply too

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def final(self) -> Path:
        return bag_path(self.run_dir, self.spec)

    @property
    def logs(self) -> Path:
        """RUN_DIR/logs/<trial>: the ros backend's process logs, kept for post-mortems."""
        return self.run_dir / "logs" / self.spec.name


@dataclass(frozen=True)
class TrialOutcome:
    """How one trial went; ``targets`` and ``knowledge_pct`` are its final figures when it finished."""

    name: str
    condition: str
    ok: bool
    seconds: float
    steps: int
    message: str = ""
    trial: int = 0
    targets: int | None = None
    knowledge_pct: float | None = None
    where: str = ""  # who ran it and how its bag came back (Dask), for the per-trial line


def plan_jobs(specs: Sequence[TrialSpec], run_dir: Path, experiment: Path, backend: Backend,
              storage: Storage, domain_base: int = DOMAIN_BASE, overrides: tuple[str, ...] = ()) -> list[TrialJob]:
    # Absolute, not resolved: extends: is relative to the file as named, also when it is a symlink.
    absolute = Path(os.path.abspath(experiment))
    return [TrialJob(spec, run_dir, absolute, backend, storage, domain_base, overrides) for spec in specs]
