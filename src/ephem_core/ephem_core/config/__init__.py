"""The configuration model: brain, world, trial and experiment, validated once.

Every parameter's unit, default, allowed range and meaning is declared once,
on its field (``brain.py``, ``world.py``, ``trial.py``);
``docs/parameters.md`` and ``config/defaults.yaml`` are generated from them
(``python -m ephem_core.config.reference --write``).
"""

from ephem_core.config.brain import EVICTION_POLICIES, BrainConfig
from ephem_core.config.experiment import DEFAULT_CONDITION, Condition, Experiment, load_experiment, merge
from ephem_core.config.overrides import Override, parse_overrides
from ephem_core.config.trial import TrialConfig, TrialSpec
from ephem_core.config.world import WorldConfig

__all__ = ["DEFAULT_CONDITION", "EVICTION_POLICIES", "BrainConfig", "Condition", "Experiment", "Override",
           "TrialConfig", "TrialSpec", "WorldConfig", "load_experiment", "merge", "parse_overrides"]
