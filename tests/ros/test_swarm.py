"""Acceptance tests of issue 5 on real processes over DDS (each test on its own domain)."""

from __future__ import annotations

import os
import signal
import time

import pytest

from ephem_core.messages import ROBOT_MISSING, ROBOT_REJOINED
from ephem_analysis.bags import iter_messages, read_bag
from ephem_bringup.engine import run_trial
from ephem_core.config import load_experiment

from .swarm_helpers import DEMO, ROOT, THREE, finish, module, wait_for_line


def run_swarm(processes, config: str, condition: str, out, *extra: str, timeout: float = 90.0):
    process = processes(module("ephem_bringup.swarm", "--config", config, "--condition", condition,
                               "--out", str(out), *extra))
    finish(process, "swarm", timeout)
    spec = load_experiment(config).spec(condition, 0)
    return spec, out / spec.name


def test_three_robots_query_response_graft(ros_domain, processes, tmp_path):
    spec, bag = run_swarm(processes, THREE, "in_range", tmp_path)
    queries = [m for topic, _, m in iter_messages(bag, {"/knowledge/query"})]
    responses = [m for topic, _, m in iter_messages(bag, {"/knowledge/response"})]
    grafts = [m for topic, _, m in iter_messages(bag) if topic.endswith("/knowledge") and m.event == "graft"]
    assert spec.kinds == ("I", "I", "M")
    assert queries
    assert all(q.asker in ("robot_0", "robot_1") for q in queries)
    # The M robot answers first; later, an I robot that learned a colour may answer the other's open query.
    assert responses
    assert responses[0].responder == "robot_2"
    learned = {(g.robot, c) for g in grafts for c in range(4) if g.learned_mask >> c & 1}
    assert all(r.responder == "robot_2" or (r.responder, r.colour) in learned for r in responses)
    first = responses[0]
    graft = next(g for g in grafts if g.robot == first.asker)
    # The asker grafts the colour it asked for, one step after the answer was sent.
    assert graft.step == first.step + 1
    assert graft.learned_mask >> first.colour & 1
    assert graft.learned_at[first.colour] == graft.step
    assert graft.innate_mask == 0


def test_out_of_range_robot_gets_no_answer(ros_domain, processes, tmp_path):
    _, bag = run_swarm(processes, THREE, "out_of_range", tmp_path)
    result = read_bag(bag)
    last = result.rows[-1]
    assert last["queries_sent"] > 0
    assert last["responses_sent"] == 0
    assert last["grafted"] == 0


@pytest.mark.timeout(180)
@pytest.mark.parametrize("transport", ["batch", "per-robot"])
@pytest.mark.parametrize("discovery", [[], ["--discovery-server"]], ids=["simple", "server"])
def test_ros_equals_inproc_for_ten_robots(ros_domain, processes, tmp_path, transport, discovery):
    spec, bag = run_swarm(processes, DEMO, "demo", tmp_path, "--agent-processes", "2", "--transport", transport,
                          *discovery, timeout=150)
    assert spec.iterations >= 2000
    assert len(spec.kinds) == 10
    result = read_bag(bag)
    from_ros = result.rows
    inproc = run_trial(spec)
    assert len(from_ros) == spec.iterations // 100 + 1
    assert from_ros == inproc
    assert inproc[-1]["grafted"] > 0
    assert inproc[-1]["delivered"] > 0  # a run where things happen
    # swarm gave every part the trial's key: every message was signed and checked (docs/robustness.md).
    assert result.verdict.authentication == "authenticated", result.verdict
    assert result.clean, result.verdict


OPEN_WINDOW = """\
# The earlier (open-window) model on the demo's 10 m arena and team: a short comm range, so most answers
# come while a query is open, from knowers that came within range after it was first announced; and a
# stop condition (15 % of 32 targets: 5, delivered by step 2400 of 3000).
extends: {earlier}
world: {{arena_width: 10.0, arena_height: 10.0, zone_size: 2.0, target_counts: [8, 8, 8, 8]}}
brain: {{comm_range: 1.0}}
trial: {{iterations: 3000, stop_at_delivered: 15, robots: {{I: 8, M: 2}}}}
conditions:
  window: {{}}
"""


@pytest.mark.timeout(180)
def test_ros_equals_inproc_with_the_open_window_and_a_stop_condition(ros_domain, processes, tmp_path):
    config = tmp_path / "window.yaml"
    config.write_text(OPEN_WINDOW.format(earlier=ROOT / "config" / "earlier_model.yaml"))
    spec, bag = run_swarm(processes, str(config), "window", tmp_path, "--agent-processes", "2", timeout=150)
    sink = Recorder()
    inproc = run_trial(spec, sinks=[sink])
    result = read_bag(bag)
    assert result.stopped_early
    assert result.rows == inproc
    assert inproc[-1]["iteration"] < spec.iterations
    assert inproc[-1]["delivered"] >= 0.15 * spec.world.n_targets
    first_announced: dict[tuple[str, int], int] = {}
    for topic, step, message in sink.messages:
        if topic == "/knowledge/query":
            first_announced.setdefault((message.asker, message.query_id), step)
    late = [m for topic, step, m in sink.messages if topic == "/knowledge/response"
            and step > first_announced[(m.asker, m.query_id)] + 1]
    assert late  # answers to repeats: the window is what made them possible


class Recorder:
    def __init__(self):
        self.messages = []

    def write(self, topic, step, message):
        self.messages.append((topic, step, message))


def test_world_survives_a_killed_agent_process(ros_domain, processes, tmp_path):
    trial = ["--config", DEMO, "--condition", "demo", "--iterations", "1500"]
    bag = tmp_path / "bag"
    recorder = processes(module("ephem_analysis.record_main", *trial, "--out", str(bag)))
    first = processes(module("ephem_agent.agents_main", *trial, "--robots", "0-4", "--wait-for-recorder"))
    second = processes(module("ephem_agent.agents_main", *trial, "--robots", "5-9", "--wait-for-recorder"))
    world = processes(module("ephem_world.world_main", *trial, "--command-timeout", "2", "--wait-for-recorder"))
    # The world waits for every robot (and the recorder) before step 0.
    wait_for_line(world, "connected; starting", 60, stream="stderr")
    # Frozen first, so the trial cannot end before the kill however fast it runs (the world can only
    # go on by declaring robots 5-9 missing), then killed.
    os.kill(second.pid, signal.SIGSTOP)
    wait_for_line(world, "sent no command", 60, stream="stderr")
    os.killpg(second.pid, signal.SIGKILL)
    finish(world, "world", 90)
    # Both exit by themselves on the world's end. (Not sent SIGINT: the agents wait, up to ACK_WAIT, for the
    # killed process's reliable knowledge readers to acknowledge, as the world does for its status reader, and
    # a SIGINT that lands in a process's interpreter shutdown kills it with -2.)
    finish(recorder, "recorder", 60)
    finish(first, "agents", 60)
    events = [m for _, _, m in iter_messages(bag, {"/world/events"})]
    missing = {m.robot for m in events if m.kind == ROBOT_MISSING}
    assert {5, 6, 7, 8, 9} <= missing, events
    # A live robot the world declared missing (its process stalled past the timeout under load) came back.
    last = {m.robot: m.kind for m in events if m.kind in (ROBOT_MISSING, ROBOT_REJOINED)}
    assert all(last[i] == ROBOT_REJOINED for i in missing - {5, 6, 7, 8, 9}), last
    steps = [step for _, _, step in iter_messages(bag, {"/clock"})]
    assert steps[-1] == 1499  # the world stepped to the end


@pytest.mark.parametrize("transport", ["batch", "per-robot"])
def test_graph_names_and_types(ros_domain, processes, transport):
    import rclpy

    trial = ["--config", THREE, "--condition", "in_range", "--iterations", "100000", "--transport", transport]
    processes(module("ephem_agent.agents_main", *trial))
    processes(module("ephem_world.world_main", *trial))
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("graph_probe", context=context)
        expected_nodes = {"world", "robot_0", "robot_1", "robot_2"}
        if transport == "batch":
            expected_nodes.add("agents_0_2")
        expected_topics = {
            "/clock": "rosgraph_msgs/msg/Clock",
            "/knowledge/query": "ephem_interfaces/msg/KnowledgeQuery",
            "/knowledge/response": "ephem_interfaces/msg/KnowledgeResponse",
            "/world/events": "ephem_interfaces/msg/WorldEvent",
            "/world/state": "ephem_interfaces/msg/WorldState",
        }
        if transport == "batch":
            expected_topics["/world/observations"] = "ephem_interfaces/msg/ObservationBatch"
            expected_topics["/world/commands"] = "ephem_interfaces/msg/CommandBatch"
        for i in range(3):
            if transport == "per-robot":
                expected_topics[f"/robot_{i}/observation"] = "ephem_interfaces/msg/Observation"
                expected_topics[f"/robot_{i}/command"] = "ephem_interfaces/msg/Command"
            expected_topics[f"/robot_{i}/knowledge"] = "ephem_interfaces/msg/KnowledgeState"
            expected_topics[f"/robot_{i}/tree"] = "std_msgs/msg/String"
            expected_topics[f"/robot_{i}/knowledge/latest"] = "ephem_interfaces/msg/KnowledgeState"
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            names = set(node.get_node_names())
            topics = dict(node.get_topic_names_and_types())
            if expected_nodes <= names and all(t in topics for t in expected_topics):
                break
            time.sleep(0.2)
        assert expected_nodes <= names, names
        for topic, type_name in expected_topics.items():
            assert topics.get(topic) == [type_name], (topic, topics.get(topic))
        # /robot_0/tree is latched: a late subscriber still gets the tree as text.
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import String

        from ephem_core.ros.qos import LATCHED

        got: list[str] = []
        node.create_subscription(String, "/robot_2/tree", lambda m: got.append(m.data), LATCHED)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 20
        while not got and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert got
        assert "handle_R" in got[-1]
        assert "handle_B" in got[-1]
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
