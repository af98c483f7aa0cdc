"""QoS profiles of ephem's topics (ROS shell only).

Lockstep needs every message: every per-step and knowledge topic is
reliable, and DDS repairs a lost delivery. A topic that collects messages
from N robots in one step needs a history of at least a step's messages
(BRIEF section 4): the knowledge writers keep every sample (``KNOWLEDGE``), and each
agents process's host reads the knowledge topics once for all its robots
(ephem_agent.host_node) with a history sized for the largest step.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

KNOWLEDGE_DEPTH = 4096  # the largest host reader (knowledge_readers)
# A host's knowledge readers. Every message a flood sends sits in the reader's
# history until its callback takes it, and a history slot keeps the size of
# the largest sample it held: memory under a flood is depth x message size.
# An honest reader holds at most the messages of two steps (the process takes
# every message of step k-1 before its robots step, and the others are at
# most one step ahead); the largest step measured held 29 messages (the demo,
# 10 robots; 12 with 50 robots, 6 with 200: docs/robustness.md, "Memory").
# 16 per robot leaves that margin many times over. A reliable KEEP_LAST reader
# whose history is full drops its oldest sample, so the margin matters.
KNOWLEDGE_READER_PER_ROBOT = 16
KNOWLEDGE_READER_MIN = 64


def reliable(depth: int) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


STEP = reliable(16)  # observation, command: one message per step and robot
# The world reads every agents process's command batch on one topic: a reader's
# history is shared by its writers, so it holds a step of every process.
BATCH = reliable(256)
# The robots' knowledge writers and the recorder's knowledge readers keep every sample: DDS's own flow
# control. A reader behind (a recorder under a flood of refused forgeries) then holds its writers back,
# and a writer keeps a sample until every reader has it, so a flood costs time, never the recording.
# With KEEP_LAST 4096 a recorder more than 4096 messages behind dropped the oldest, genuine queries
# included, in a bag still called complete (test_hostile.py's flood on the 10 m demo, every run; it
# passes with KEEP_ALL, quiet and under `make test-stress`). The hosts' readers stay KEEP_LAST
# (knowledge_readers): they are in the lockstep, at most two steps behind.
KNOWLEDGE = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)  # queries and responses of every robot
# A host's reader of the world's observation batches keeps every sample too. Under a flood of junk
# or replayed batches a KEEP_LAST reader pushed the world's batch out of its history before the host
# took it: every robot went missing, and the trial crawled at one command timeout per step (10
# robots, 2000 steps, a 30 s flood: 21 steps in 180 s; tests/robustness/test_observation_flood.py). A KEEP_ALL reader that is full
# refuses new samples instead; the world's reliable writer sends its batch again until it is taken.
OBSERVATIONS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)


def knowledge_readers(robots: int) -> QoSProfile:
    """The QoS of a host's subscriptions to the knowledge topics, in a trial of ``robots`` robots."""
    return reliable(min(KNOWLEDGE_DEPTH, max(KNOWLEDGE_READER_MIN, KNOWLEDGE_READER_PER_ROBOT * robots)))
# Knowledge states, events, world state, clock. A KEEP_LAST history overwrites a sample its reader
# has not taken yet: under the rogue flood (every refusal is a state) a recorder behind by 1024 of a
# robot's states lost one of them, a graft, in a bag still called complete. Histories
# grow on demand (fastdds_profile), so the depth costs memory only while a recorder is behind.
RECORDED = reliable(16384)
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)  # /robot_<i>/tree
# recorder/ready: one latched sample from each of several recorders. A KEEP_LAST reader holds its depth over
# all writers of a topic: at depth 1 a second recorder's sample could replace the first before it is taken.
READY = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL)
