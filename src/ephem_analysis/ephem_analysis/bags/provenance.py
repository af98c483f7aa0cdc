"""Provenance of a bag: the software version (``git describe``) and the ``custom_data`` of a trial.

``custom_data`` (strings only, rosbag2 v9): ``ephem.spec`` (the trial spec
dict as JSON: config, condition, trial, seed, iterations, kinds, ...),
``ephem.condition``, ``ephem.trial``, ``ephem.seed``, ``ephem.version``
(software version), ``ephem.format`` (this layout's version), and at close
``ephem.last_step`` and ``ephem.closed`` (see :mod:`.writer`).
"""

from __future__ import annotations

import contextlib
import functools
import json
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["FORMAT_VERSION", "custom_data_for", "decode_custom_data", "software_version"]

FORMAT_VERSION = "1"

@functools.lru_cache(maxsize=1)
def software_version() -> str:
    """``ephem <package version> (git <commit>[-dirty]); rosbags <version>``, best effort."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        ours = version("ephem_analysis")
    except PackageNotFoundError:
        ours = _setup_version() or "unknown"
    parts = [f"ephem {ours}"]
    commit = _git_commit()
    if commit:
        parts[0] += f" (git {commit})"
    with contextlib.suppress(PackageNotFoundError):  # not installed as a distribution: not named
        parts.append(f"rosbags {version('rosbags')}")
    parts.append(f"python {sys.version.split()[0]}")
    return "; ".join(parts)


def _setup_version() -> str | None:
    setup = Path(__file__).resolve().parents[2] / "setup.py"
    try:
        for line in setup.read_text(encoding="utf-8").splitlines():
            line = line.strip()
            if line.startswith("version="):
                return line.split("=", 1)[1].strip(" ,\"'")
    except OSError:
        pass
    return None


def _git_commit() -> str | None:
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(here), "describe", "--always", "--dirty", "--abbrev=12"],
            capture_output=True, text=True, timeout=5, check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def custom_data_for(metadata: Mapping[str, Any]) -> dict[str, str]:
    """The bag's ``custom_data`` (all strings) for a trial spec dict."""
    data = {
        "ephem.format": FORMAT_VERSION,
        "ephem.spec": json.dumps(metadata, sort_keys=True, default=_json_default),
        "ephem.version": software_version(),
    }
    for key in ("experiment", "condition", "trial", "seed", "iterations"):
        if key in metadata:
            data[f"ephem.{key}"] = str(metadata[key])
    return data


def _json_default(value: Any) -> Any:
    if isinstance(value, (tuple, set)):
        return list(value)
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def decode_custom_data(custom: Mapping[str, str] | None) -> dict[str, Any]:
    """``{"spec": {...}, "version": ..., ...}`` from a bag's ``custom_data``."""
    custom = dict(custom or {})
    out: dict[str, Any] = {key.removeprefix("ephem."): value for key, value in custom.items()}
    if "ephem.spec" in custom:
        out["spec"] = json.loads(custom["ephem.spec"])
    return out
