"""ROS parameters as ``--set`` overrides: ``--ros-args -p brain.comm_range:=2`` and ``--params-file FILE``.

Every process of a trial must run the same trial, so the trial's parameters
are the model's dotted keys (``brain.comm_range``, ``world.dt``,
``trial.iterations``, ``conditions.T1K.brain.memory_size``), the same for
every node: ``-p KEY:=VALUE`` means ``--set KEY=VALUE``, and a params file's
``ros__parameters`` (under ``/**`` or a node's name, nested mappings joined
with dots) mean one ``--set`` each. A parameter the model does not know is
refused (with a did-you-mean), never ignored; only ROS's own ``use_sim_time``
and ``qos_overrides.*`` pass through to rclpy.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from ephem_core.config.loading import read_config_file
from ephem_core.config.overrides import SECTION_CLASSES, parse_override
from ephem_core.errors import ConfigError

__all__ = ["ros_parameter_overrides"]

ROS_OWN = ("use_sim_time",)
ROS_OWN_PREFIXES = ("qos_overrides.",)
OURS = (*SECTION_CLASSES, "conditions")


def ros_parameter_overrides(ros_args: Sequence[str]) -> list[str]:
    """The ``--set`` texts that the ``-p`` and ``--params-file`` options of a ``--ros-args`` tail mean."""
    out: list[str] = []
    args = list(ros_args)
    i = 0
    while i < len(args):
        arg = args[i]
        if arg in ("-p", "--param", "--params-file"):
            if i + 1 >= len(args):
                raise ConfigError(f"--ros-args {arg}: needs a value")
            value = args[i + 1]
            if arg == "--params-file":
                out += _from_file(Path(value))
            else:
                out += _from_param(value)
            i += 2
            continue
        i += 1
    for text in out:
        parse_override(text)  # typed and checked now, naming the parameter
    return out


def _from_param(text: str) -> list[str]:
    name, sep, value = text.partition(":=")
    where = f"--ros-args -p {text}"
    if not sep:
        raise ConfigError(f"{where}: expected NAME:=VALUE")
    if ":" in name:
        raise ConfigError(f"{where}: a node's own value ({name.split(':')[0]}:...) is not supported: every node of "
                          "a trial runs the same trial; give -p NAME:=VALUE")
    return _ours(name, value, where)


def _ours(name: str, value: str, where: str) -> list[str]:
    if name in ROS_OWN or name.startswith(ROS_OWN_PREFIXES):
        return []
    if name.split(".")[0] not in OURS:
        raise ConfigError(f"{where}: unknown parameter {name!r} (the trial's parameters are dotted keys such as "
                          "brain.comm_range, docs/parameters.md)")
    return [f"{name}={value}"]


def _from_file(path: Path) -> list[str]:
    data = read_config_file(path)
    where = f"--params-file {path}"
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: must be a mapping of node names to {{ros__parameters: ...}}")
    out: list[str] = []
    for node, content in data.items():
        if not isinstance(content, Mapping) or set(content) != {"ros__parameters"}:
            raise ConfigError(f"{where}: {node}: must hold exactly one key, ros__parameters")
        for name, value in _flatten(content["ros__parameters"], "", f"{where}: {node}"):
            out += _ours(name, _text(value), f"{where}: {node}: {name}")
    return out


def _flatten(values: Any, prefix: str, where: str) -> list[tuple[str, Any]]:
    if not isinstance(values, Mapping):
        raise ConfigError(f"{where}: ros__parameters must be a mapping")
    out: list[tuple[str, Any]] = []
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and name != "trial.robots":
            out += _flatten(value, name + ".", where)
        else:
            out.append((name, value))
    return out


def _text(value: Any) -> str:
    """A YAML value as ``--set`` text (which the model reads back by the parameter's type)."""
    if isinstance(value, str):
        return value
    return str(yaml.safe_dump(value, default_flow_style=True)).strip().removesuffix("...").strip()
