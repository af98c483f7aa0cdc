"""One trial, one config: the digest of a trial's effective configuration, and what differs between two.

The world publishes its ``TrialSpec.to_dict()`` and this digest before step 0
(``/world/config``); agents and recorder compare them with their own and
refuse to start on a difference (ephem_core.ros.graph.TrialEndWatch). The
experiment's name is its file's name and is left out: the same settings under
another file name run the same trial. The condition's name, the trial's index
and its seed are in: they place the bag and make its random numbers.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from typing import Any

__all__ = ["differences", "fingerprint", "flatten"]

IGNORED = ("experiment",)
LISTED = 5  # differences named in one line; the rest are counted


def flatten(config: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"brain": {"comm_range": 3.0}}`` -> ``{"brain.comm_range": 3.0}`` (lists stay whole)."""
    flat: dict[str, Any] = {}
    for key, value in config.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, f"{name}."))
        else:
            flat[name] = value
    return flat


def _kept(config: Mapping[str, Any]) -> dict[str, Any]:
    # Through JSON: tuples and lists compare alike, as they arrive from the wire.
    plain = json.loads(json.dumps(config, default=str))
    return {key: value for key, value in flatten(plain).items() if key.split(".")[0] not in IGNORED}


def fingerprint(config: Mapping[str, Any]) -> str:
    """16 hex digits of SHA-256 over the canonical JSON of the configuration (the experiment's name aside)."""
    return hashlib.sha256(json.dumps(_kept(config), sort_keys=True).encode()).hexdigest()[:16]


def differences(theirs: Mapping[str, Any], mine: Mapping[str, Any], who: str = "world") -> str:
    """``"brain.comm_range (world 3.0, here 1.5)"``, one entry per key that differs ("" when none)."""
    a, b = _kept(theirs), _kept(mine)
    keys = sorted(k for k in set(a) | set(b) if a.get(k, "(none)") != b.get(k, "(none)"))
    listed = ", ".join(f"{k} ({who} {a.get(k, '(none)')!r}, here {b.get(k, '(none)')!r})" for k in keys[:LISTED])
    return listed + (f", and {len(keys) - LISTED} more" if len(keys) > LISTED else "")
