"""An agents process hears its own robots in-process: DDS matches no writer of the process with its readers.

Each case runs in a process of its own: Fast DDS reads the profile when the
process's first participant is made.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

from ephem_core.ros import fastdds_profile

from .swarm_helpers import DEMO

PROBE = f"""
import json, time
from types import SimpleNamespace
from ephem_core.ros import spin
from ephem_core.config import load_experiment
from ephem_core.messages import Command, KnowledgeQuery
from rclpy.experimental.events_executor import EventsExecutor

own = spin.init("probe", [], ignore_local_endpoints=True)
from ephem_agent.agent_node import AgentNode
from ephem_agent.host_node import AgentsHost

spec = load_experiment({str(DEMO)!r}).spec("demo", 0)
host = AgentsHost(spec, [0, 1], 5.0, True, None, 0, own)
robots = [AgentNode(spec, i, 7, host, None, True) for i in (0, 1)]
host.attach(robots)
executor = EventsExecutor()
for node in [host, *robots]:
    executor.add_node(node)

def spin_for(seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)

spin_for(1.5)
query = KnowledgeQuery(step=0, seq=1, query_id=1, asker="robot_0", x=0.0, y=0.0, colour=0)
robots[0].brain.step = lambda observation, inbox, ordered: (Command(0, 0.0, 0.0, 0, -1, 1), [query], [])
robots[0].step(SimpleNamespace(step=0), [])
spin_for(1.0)
print(json.dumps({{
    "own_ear": own,
    "writer_matched": robots[0].pub_query.get_subscription_count(),
    "reader_matched": host.sub_query.get_publisher_count(),
    "knowledge_readers": robots[0].knowledge_readers(),
    "graph_readers": host.count_subscribers("/knowledge/query"),
    "held": host.barrier.inbox.held(0),
    "refused": [dict(robot.brain.refused) for robot in robots],
    "short": host.short(),
}}))
"""


def probe(env_extra: dict[str, str]) -> dict[str, object]:
    env = {k: v for k, v in os.environ.items() if k not in (fastdds_profile.ENV, fastdds_profile.ENV_V3)}
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120,
                         env={**env, **env_extra}, stdin=subprocess.DEVNULL)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_robots_message_reaches_its_own_host_once_and_not_through_dds(ros_domain):
    seen = probe({})
    assert seen["own_ear"] is True
    assert seen["writer_matched"] == 0
    assert seen["reader_matched"] == 0
    assert seen["graph_readers"] == 1  # the graph still shows the host's subscription
    assert seen["knowledge_readers"] == 1  # the host counts as the robot's reader: it hears it in-process
    assert seen["held"] == 1
    assert seen["refused"] == [{}, {}]
    assert "query writers 0/8" in "; ".join(seen["short"])  # the other processes' 8 robots, not all 10


def test_with_a_profile_of_the_users_own_the_host_hears_its_robots_from_dds(ros_domain, tmp_path):
    mine = tmp_path / "mine.xml"
    mine.write_text(fastdds_profile.profile_xml())
    seen = probe({fastdds_profile.ENV: str(mine)})
    assert seen["own_ear"] is False
    assert seen["writer_matched"] == 1
    assert seen["reader_matched"] == 2
    assert seen["knowledge_readers"] == 1
    assert seen["held"] == 1
    assert seen["refused"] == [{}, {}]
    assert "query writers 2/10" in "; ".join(seen["short"])


def test_the_agents_profile_alone_ignores_local_endpoints():
    assert "fastdds.ignore_local_endpoints" in fastdds_profile.profile_xml(ignore_local_endpoints=True)
    assert "ignore_local_endpoints" not in fastdds_profile.profile_xml()
