"""The names of a world's lockstep peers (``--lockstep-peer NODE``), checked before any ROS is started.

The peers themselves are :mod:`ephem_world.peers_node` (docs/lockstep.md, "Lockstep peers").
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from ephem_core.errors import ConfigError

WORLD, RECORDER = "world", "recorder"  # node names of the trial's own (ephem_core.ros.graph)
_NODE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def check_peer_names(names: Sequence[str], robot_names: Sequence[str]) -> list[str]:
    """The ``--lockstep-peer`` names, each once, or a ConfigError naming the bad one."""
    taken = {WORLD, RECORDER, *robot_names}
    for name in names:
        if not _NODE_NAME.fullmatch(name):
            raise ConfigError(f"--lockstep-peer {name[:40]!r}: expected a ROS node name (letters, digits and _, "
                              "not starting with a digit)")
        if name in taken:
            raise ConfigError(f"--lockstep-peer {name!r}: the name of a node of the trial itself")
        if names.count(name) > 1:
            raise ConfigError(f"--lockstep-peer {name!r}: given twice")
    return list(names)


