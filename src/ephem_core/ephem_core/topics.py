"""Topic names, shared by the nodes, the engine's sinks and the recorder (docs/interfaces.md).

The names are relative, so every node honours ``--ros-args -r __ns:=/swarm_a``:
a whole swarm (world, agents, recorder) moves into its namespace, and two
swarms in two namespaces share one ROS domain without hearing each other. In
the root namespace they resolve to the names of older versions
(``knowledge/query`` is ``/knowledge/query``).

A bag stores every topic under its :func:`recorded` name: the name in the root
namespace, whatever namespace the swarm ran in, so the analysis reads a bag
of a namespaced swarm like any other, and the ``inproc`` engine hands its
sinks the same names.
"""

from __future__ import annotations

import re

from ephem_core.errors import ConfigError

QUERY = "knowledge/query"
RESPONSE = "knowledge/response"
# Every robot's knowledge states on one topic (N writers, like the two above): what the recorder reads,
# and writes under each robot's /robot_<i>/knowledge in the bag. One reader where 1000 per-robot readers
# stalled its participant's knowledge streams (docs/performance.md, "1000 robots").
STATES = "knowledge/states"
EVENTS = "world/events"
STATE = "world/state"
# Relative as well: ROS sim time (use_sim_time) reads the absolute /clock, which
# is this name in the root namespace. In a namespace every ephem process remaps
# /clock to its own namespace's clock (ephem_core.ros.spin.init), so two
# namespaced swarms do not share one clock. A tool outside ephem that wants a
# namespaced swarm's sim time remaps it the same way: -r /clock:=/swarm_a/clock.
CLOCK = "clock"
# The world announces the end of the trial here (latched, ephem_interfaces/TrialStatus, signed; JSON:
# ephem_core.integrity.trial_end_text); agents and recorder exit on it.
STATUS = "world/status"
# The world's effective configuration and its fingerprint (latched, ephem_interfaces/TrialConfig, signed),
# before step 0: agents and recorder refuse to start on a difference (ephem_core.config.fingerprint).
CONFIG = "world/config"
# A recorder says here that it can record the whole trial (latched, ephem_interfaces/TrialStatus, signed;
# JSON: ephem_analysis.record_node.ready_text): its readers have matched every writer of the trial and it
# holds the world's configuration. With --wait-for-recorder the world starts step 0 on it.
RECORDER_READY = "recorder/ready"
# The batch transport (the default, docs/lockstep.md): one observation message per step
# for every agents process, one command message back from each.
OBSERVATIONS = "world/observations"
COMMANDS = "world/commands"


def recorded(topic: str) -> str:
    """The name a bag stores ``topic`` under: its name in the root namespace (``/knowledge/query``)."""
    return "/" + topic.lstrip("/")


def observation(robot: str) -> str:
    return f"{robot}/observation"


def command(robot: str) -> str:
    return f"{robot}/command"


def knowledge(robot: str) -> str:
    return f"{robot}/knowledge"


def knowledge_latest(robot: str) -> str:
    """The robot's latest KnowledgeState, latched: what a late reader (markers, the viewer) starts from."""
    return f"{robot}/knowledge/latest"


def tree(robot: str) -> str:
    """The robot's behaviour tree as display text, latched: for people (``ros2 topic echo``), not for programs."""
    return f"{robot}/tree"


_NAMESPACE = re.compile(r"(/[A-Za-z_][A-Za-z0-9_]*)+")


def check_namespace(namespace: str) -> str:
    """``namespace`` if it is a ROS namespace every ephem node can run in (``/swarm_a``), else a ConfigError."""
    if not _NAMESPACE.fullmatch(namespace):
        raise ConfigError(f"--namespace {namespace!r}: expected an absolute ROS namespace such as /swarm_a "
                          "(names of letters, digits and _, not starting with a digit, each after one /)")
    return namespace
