"""Acceptance test of issue 2: a knowledge query and response between two
processes over DDS, every field checked, and the topics visible in rclpy's
graph API with the ephem_interfaces types."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

PEER = str(Path(__file__).parent / "peers" / "knowledge_peer.py")
TIMEOUT = 30.0  # seconds the peers may take; the test waits a little longer

# Values chosen to catch truncation and rounding: the unsigned 32-bit maximum,
# floats that are not short decimals, the extremes of float64.
QUERY = {
    "step": 4294967295,
    "seq": 3,
    "query_id": 123456789,
    "asker": "robot_49",
    "x": 0.1,
    "y": -1234.5678e-3,
    "colour": 3,
}
RESPONSE = {
    "step": 4294967294,
    "seq": 17,
    "query_id": 123456789,
    "responder": "robot_0",
    "asker": "robot_49",
    "x": 2.2250738585072014e-308,
    "y": 1.7976931348623157e308,
    "colour": 3,
    "subtree": "ephem/1 seq(sense(colour=B),sel(deliver(colour=B,radius=1.0,x=1.0,y=19.0),fetch(colour=B,reach=0.25)))",
}


def result_of(process: subprocess.Popen, name: str) -> dict:
    try:
        out, err = process.communicate(timeout=TIMEOUT + 10)
    except subprocess.TimeoutExpired:
        process.kill()
        out, err = process.communicate()
        raise AssertionError(f"{name} did not finish within {TIMEOUT + 10} s\nstdout:\n{out}\nstderr:\n{err}") from None
    lines = [line for line in out.splitlines() if line.startswith("RESULT ")]
    failed = f"{name} failed (exit {process.returncode})\nstdout:\n{out}\nstderr:\n{err}"
    assert process.returncode == 0, failed
    assert lines, failed
    return json.loads(lines[-1][len("RESULT ") :])


def test_query_and_response_cross_processes(ros_domain, processes):
    responder = processes(
        [
            sys.executable,
            PEER,
            "responder",
            "--response",
            json.dumps(RESPONSE),
            "--node-name",
            "test_responder",
            "--timeout",
            str(TIMEOUT),
        ],
        env=ros_domain.env,
    )
    asker = processes(
        [
            sys.executable,
            PEER,
            "asker",
            "--query",
            json.dumps(QUERY),
            "--node-name",
            "test_asker",
            "--peer",
            "test_responder",
            "--timeout",
            str(TIMEOUT),
        ],
        env=ros_domain.env,
    )
    asked = result_of(asker, "asker")
    answered = result_of(responder, "responder")

    # The responder received the query: every field, exactly.
    assert set(answered["fields"]) == set(QUERY), "KnowledgeQuery has fields this test does not check"
    assert answered["query"] == QUERY
    # The asker received the response: every field, exactly.
    assert set(asked["fields"]) == set(RESPONSE), "KnowledgeResponse has fields this test does not check"
    assert asked["response"] == RESPONSE
    for name, value in RESPONSE.items():
        assert type(asked["response"][name]) is type(value), name

    # The graph API shows both topics with their ephem_interfaces types...
    topics = asked["topics"]
    assert topics["/knowledge/query"] == ["ephem_interfaces/msg/KnowledgeQuery"]
    assert topics["/knowledge/response"] == ["ephem_interfaces/msg/KnowledgeResponse"]
    # ...and the other process's endpoints on them, reliable.
    remote_sub = [e for e in asked["query_subscribers"] if e["node"] == "test_responder"]
    remote_pub = [e for e in asked["response_publishers"] if e["node"] == "test_responder"]
    assert remote_sub == [
        {"node": "test_responder", "type": "ephem_interfaces/msg/KnowledgeQuery", "reliability": "RELIABLE"}
    ]
    assert remote_pub == [
        {"node": "test_responder", "type": "ephem_interfaces/msg/KnowledgeResponse", "reliability": "RELIABLE"}
    ]
    assert answered["asker_left"]


def test_ros_domain_is_private(ros_domain):
    import os

    assert 1 <= ros_domain.domain_id <= 101
    assert os.environ["ROS_DOMAIN_ID"] == str(ros_domain.domain_id) == ros_domain.env["ROS_DOMAIN_ID"]
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
