"""A node's effective configuration as read-only ROS parameters (``ros2 param list /world``).

The values are the trial's effective config (``TrialSpec.to_dict()``), under
the same dotted keys that ``--set`` and ``-p KEY:=VALUE`` take. They are
read-only: a trial's parameters are fixed once it runs, and changing them
goes through ``--set`` (or ``-p`` at start), which validates them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

__all__ = ["declare_read_only", "flat_parameters"]


def flat_parameters(values: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested values with dotted keys; None (an unset optional, e.g. no stop condition) left out."""
    flat: dict[str, Any] = {}
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flat_parameters(value, f"{name}."))
        elif value is not None:
            flat[name] = list(value) if isinstance(value, tuple) else value
    return flat


def declare_read_only(node: Node, values: Mapping[str, Any]) -> None:
    descriptor = ParameterDescriptor(read_only=True, description="the trial's effective config (read-only)")
    for name, value in sorted(flat_parameters(values).items()):
        node.declare_parameter(name, value, descriptor)
