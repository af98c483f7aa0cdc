"""Topic names, shared by the nodes, the engine's sinks and the recorder (docs/interfaces.md)."""

from __future__ import annotations

QUERY = "/knowledge/query"
RESPONSE = "/knowledge/response"
EVENTS = "/world/events"
STATE = "/world/state"
CLOCK = "/clock"
# The world announces the end of the trial here (latched, std_msgs/String, JSON:
# ephem_core.integrity.trial_end_text); agents and recorder exit on it.
STATUS = "/world/status"


def observation(robot: str) -> str:
    return f"/{robot}/observation"


def command(robot: str) -> str:
    return f"/{robot}/command"


def knowledge(robot: str) -> str:
    return f"/{robot}/knowledge"


def tree(robot: str) -> str:
    return f"/{robot}/tree"
