"""QoS profiles of ephem's topics (ROS shell only).

Lockstep needs every message: all per-step and knowledge topics are
reliable. A topic that collects messages from N robots in one step needs a
history of at least N (BRIEF section 4), so the knowledge topics keep
``KNOWLEDGE_DEPTH`` messages per reader.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

KNOWLEDGE_DEPTH = 4096


def reliable(depth: int) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


STEP = reliable(16)  # observation, command: one message per step and robot
# The world reads every agents process's command batch on one topic: a reader's
# history is shared by its writers, so it holds a step of every process.
BATCH = reliable(256)
KNOWLEDGE = reliable(KNOWLEDGE_DEPTH)  # queries and responses of every robot
RECORDED = reliable(1024)  # knowledge states, events, world state, clock
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)  # /robot_<i>/tree
