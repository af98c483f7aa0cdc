"""QoS profiles of ephem's topics (ROS shell only).

Lockstep needs every message: all per-step and knowledge topics are
reliable, except a robot's own readers of the knowledge topics (below). A
topic that collects messages from N robots in one step needs a history of at
least N (BRIEF section 4), so the knowledge topics keep ``KNOWLEDGE_DEPTH``
messages per reader.

A robot's knowledge readers are best-effort: the 2 N^2 pairs between the
robots' knowledge writers and readers are what a swarm's start-up spends its
time on, and a reliable pair costs Fast DDS timers and acknowledgements of
its own (6x the start-up of best-effort pairs at N = 600, bench/match_bench.py).
The lockstep itself makes them reliable: a robot knows which messages of a
step it waits for (the world's ``knowledge_sent``), and a robot whose world
stands still sends its last two steps' messages again (ephem_agent.resend),
until the barrier has them all. The writers stay reliable, so the recorder's
reliable readers still get every message once.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

KNOWLEDGE_DEPTH = 4096
# A robot's own knowledge readers (issue 15, item 11). Every message a flood
# sends sits in every reader's history until its callback takes it, and a
# history slot keeps the size of the largest sample it held: an agents
# process's memory under a flood is depth x readers x message size (4096 x 5
# x 1 MB was 4 GB). An honest reader holds at most the messages of two steps
# (a robot takes every message of step k-1 before it steps, and the others
# are at most one step ahead); the largest step measured held 29 messages (the
# demo, 10 robots; 12 with 50 robots, 6 with 200: docs/robustness.md,
# "Memory"). 16 per robot leaves that margin many times over.
KNOWLEDGE_READER_PER_ROBOT = 16
KNOWLEDGE_READER_MIN = 64


def reliable(depth: int) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


STEP = reliable(16)  # observation, command: one message per step and robot
# The world reads every agents process's command batch on one topic: a reader's
# history is shared by its writers, so it holds a step of every process.
BATCH = reliable(256)
KNOWLEDGE = reliable(KNOWLEDGE_DEPTH)  # queries and responses of every robot


def knowledge_readers(robots: int) -> QoSProfile:
    """The QoS of a robot's own subscriptions to the knowledge topics, in a trial of ``robots`` robots."""
    depth = min(KNOWLEDGE_DEPTH, max(KNOWLEDGE_READER_MIN, KNOWLEDGE_READER_PER_ROBOT * robots))
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)
# Knowledge states, events, world state, clock. A KEEP_LAST history overwrites a sample its reader
# has not taken yet: under the rogue flood (every refusal is a state) a recorder behind by 1024 of a
# robot's states lost one of them, a graft, in a bag still called complete (session 4). Histories
# grow on demand (fastdds_profile), so the depth costs memory only while a recorder is behind.
RECORDED = reliable(16384)
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)  # /robot_<i>/tree
