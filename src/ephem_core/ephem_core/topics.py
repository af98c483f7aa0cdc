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
# The batch transport (the default, docs/lockstep.md): one observation message per step
# for every agents process, one command message back from each.
OBSERVATIONS = "/world/observations"
COMMANDS = "/world/commands"


def observation(robot: str) -> str:
    return f"/{robot}/observation"


def command(robot: str) -> str:
    return f"/{robot}/command"


def knowledge(robot: str) -> str:
    return f"/{robot}/knowledge"


def knowledge_latest(robot: str) -> str:
    """The robot's latest KnowledgeState, latched: what a late reader (markers, the viewer) starts from."""
    return f"/{robot}/knowledge/latest"


def tree(robot: str) -> str:
    """The robot's behaviour tree as display text, latched: for people (``ros2 topic echo``), not for programs."""
    return f"/{robot}/tree"
