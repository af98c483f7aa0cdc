"""Reading one config file safely: a regular file, at most 1 MiB, YAML nested at most 50 deep.

A config path may come from anyone (``--config``, an ``extends:`` line), so
reading it must end quickly with a clear ConfigError whatever it points at:
a FIFO would block ``open`` until a writer comes, ``/dev/zero`` never ends,
100,000 nested brackets overflow PyYAML's recursive composer, and a few
nested aliases expand to billions of nodes once merged.
"""

from __future__ import annotations

import os
import re
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import yaml

from ephem_core.errors import ConfigError

__all__ = ["MAX_CONFIG_BYTES", "MAX_DEPTH", "MAX_NODES", "read_config_file"]

MAX_CONFIG_BYTES = 1 << 20  # the study's files are ~1 KB
MAX_DEPTH = 50  # nesting of mappings and lists; ours nest 3 deep
MAX_NODES = 100_000  # scalars, mappings and lists after aliases are expanded


# A SafeLoader that also reads ``1e-3`` and ``1e+7`` as numbers (YAML 1.2; PyYAML's 1.1 wants ``1.0e-3``).
# Made with type(): PyYAML has no type information, and mypy refuses a class statement on Any.
_Loader: Any = type("_Loader", (yaml.SafeLoader,), {})
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*(\.[0-9_]*)?[eE][-+]?[0-9]+$"), list("-+0123456789"))


def read_config_file(path: Path) -> Any:
    """The YAML content of ``path`` (None for an empty file); ConfigError for anything else."""
    text = _read_text(path)
    _check_depth(text, path)
    try:
        data = yaml.load(text, Loader=_Loader)  # a SafeLoader: no arbitrary objects
    except yaml.YAMLError as error:
        raise ConfigError(f"{path}: not valid YAML ({_one_line(error)})") from None
    except RecursionError:  # pragma: no cover - _check_depth refuses such nesting first
        raise ConfigError(f"{path}: nested too deeply") from None
    _check_size(data, path)
    return data


def _read_text(path: Path) -> str:
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such config file") from None
    except OSError as error:
        raise ConfigError(f"{path}: cannot read ({error.strerror or error})") from None
    if stat.S_ISDIR(info.st_mode):
        raise ConfigError(f"{path}: is a directory, not a config file")
    if not stat.S_ISREG(info.st_mode):
        raise ConfigError(f"{path}: not a regular file (a {_file_kind(info.st_mode)}); give a YAML file")
    if info.st_size > MAX_CONFIG_BYTES:
        raise ConfigError(f"{path}: too large for a config file ({info.st_size} bytes, at most {MAX_CONFIG_BYTES})")
    try:
        # O_NONBLOCK: should the path become a FIFO after the check, open does not wait for a writer.
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        with os.fdopen(fd, "rb") as handle:
            raw = handle.read(MAX_CONFIG_BYTES + 1)
    except OSError as error:
        raise ConfigError(f"{path}: cannot read ({error.strerror or error})") from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(f"{path}: too large for a config file (more than {MAX_CONFIG_BYTES} bytes)")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ConfigError(f"{path}: not UTF-8 text (byte {error.start})") from None


def _file_kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "device"
    if stat.S_ISSOCK(mode):
        return "socket"
    return "special file"


def _check_depth(text: str, path: Path) -> None:
    """Refuse deep nesting from the event stream (PyYAML's parser is iterative, its composer recursive)."""
    depth = 0
    try:
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, yaml.CollectionStartEvent):
                depth += 1
                if depth > MAX_DEPTH:
                    raise ConfigError(f"{path}: nested more than {MAX_DEPTH} levels deep")
            elif isinstance(event, yaml.CollectionEndEvent):
                depth -= 1
    except yaml.YAMLError as error:
        raise ConfigError(f"{path}: not valid YAML ({_one_line(error)})") from None


def _check_size(data: Any, path: Path) -> None:
    """Count nodes as merging would copy them (aliases expanded), stopping at MAX_NODES."""
    for count, _ in enumerate(_walk(data), 1):
        if count > MAX_NODES:
            raise ConfigError(f"{path}: more than {MAX_NODES} values once aliases are expanded")


def _walk(data: Any) -> Iterator[Any]:
    stack = [data]
    while stack:
        node = stack.pop()
        yield node
        if isinstance(node, dict):
            stack.extend(node.keys())
            stack.extend(node.values())
        elif isinstance(node, list):
            stack.extend(node)


def _one_line(error: yaml.YAMLError) -> str:
    return " ".join(str(error).split())
