"""A node's effective configuration as read-only ROS parameters (``ros2 param list /world``).

The values are the trial's effective config (``TrialSpec.to_dict()``), under
the very keys that a config file, ``--set`` and ``-p KEY:=VALUE`` take
(``brain.comm_range``, ``trial.iterations``, ``trial.robots.I``), so a value
read with ``ros2 param get`` can be given back with ``-p``. The trial's place
(not a setting) is under ``run.``: ``run.experiment``, ``run.condition``,
``run.trial``, ``run.seed``. They are read-only: a trial's parameters are
fixed once it runs, and changing them goes through ``--set`` (or ``-p`` at
start), which validates them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from ephem_core.config.fingerprint import flatten

if TYPE_CHECKING:
    from rclpy.node import Node

__all__ = ["config_parameters", "declare_read_only", "flat_parameters"]


def flat_parameters(values: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested values with dotted keys; None (an unset optional, e.g. no stop condition) left out."""
    return {name: list(value) if isinstance(value, tuple) else value
            for name, value in flatten(values, prefix).items() if value is not None}


def config_parameters(spec: Mapping[str, Any]) -> dict[str, Any]:
    """A trial spec's data (``TrialSpec.to_dict()``) as parameters named by the config keys, plus ``run.*``."""
    from ephem_core.config.overrides import all_keys

    kinds = str(spec.get("kinds", ""))
    trial = {
        "iterations": spec.get("iterations"),
        "base_seed": int(spec.get("seed", 0)) - int(spec.get("trial", 0)),
        "stop_at_delivered": spec.get("stop_at_delivered"),
        "robots": {kind: kinds.count(kind) for kind in sorted(set(kinds))},
    }
    run = {name: spec.get(name) for name in ("experiment", "condition", "trial", "seed")}
    settings = flat_parameters({"world": spec.get("world") or {}, "brain": spec.get("brain") or {}, "trial": trial})
    keys = set(all_keys())
    # Derived values (brain.sharing, brain.cruise_speed, ...) are no keys: they follow from the others.
    kept = {k: v for k, v in settings.items() if k in keys}
    return {**kept, **flat_parameters({"run": run})}


def declare_read_only(node: Node, values: Mapping[str, Any]) -> None:
    """Declare a trial spec's data (``TrialSpec.to_dict()``) as the node's read-only parameters."""
    from rcl_interfaces.msg import ParameterDescriptor

    descriptor = ParameterDescriptor(read_only=True, description="the trial's effective config (read-only)")
    for name, value in sorted(config_parameters(values).items()):
        node.declare_parameter(name, value, descriptor)
