"""Acceptance of issue 9 in headless Chromium: the page of `view`, live from a 5-robot run and from a bag.

Each test reads the page's machine-readable state (``#ephem-state`` data
attributes and ``window.ephemState``), checks that the robots drawn match
the trial and that the step counter advances, and saves a screenshot as a
test artefact (the test's tmp dir, copied to ``test-artifacts/``).
"""

from __future__ import annotations

import json
import time

import pytest

from .helpers import FIVE, module, view_url, wait_for_line

STATE = ("JSON.stringify({data: Object.assign({}, document.getElementById('ephem-state').dataset),"
         " js: window.ephemState})")


def page_state(chrome) -> dict:
    both = json.loads(chrome.evaluate(STATE))  # one evaluation: the page cannot change in between
    data, js = both["data"], both["js"]
    # The data attributes and window.ephemState say the same.
    assert int(data["robots"]) == js["robots"], (data, js)
    assert int(data["step"]) == js["step"], (data, js)
    return {**data, "js": js}


@pytest.mark.timeout(90)
def test_live_page_draws_five_robots_and_the_step_advances(ros_domain, processes, browser, tmp_path, artifact):
    trial = ["--config", FIVE, "--condition", "view", "--iterations", "1000000"]
    viewer = processes(module("ephem_analysis.view_main", *trial, "--port", "0"))
    url = view_url(viewer)  # a viewer started before the trial, which then starts as usual
    processes(module("ephem_agent.agents_main", *trial))
    world = processes(module("ephem_world.world_main", *trial))
    wait_for_line(world, "connected; starting", 45, stream="stderr")

    chrome = browser()
    chrome.navigate(url)
    chrome.wait_for("(window.ephemState || {}).robots === 5 && window.ephemState.step > 0", 30)
    first = page_state(chrome)
    assert first["mode"] == "live"
    assert int(first["frames"]) >= 1
    assert int(first["targets"]) > 0
    chrome.wait_for(f"window.ephemState.step > {first['step']} && window.ephemState.frameStep > {first['frameStep']}",
                    20)
    second = page_state(chrome)
    assert int(second["step"]) > int(first["step"])
    assert int(second["robots"]) == 5
    assert second["js"]["speed"].endswith("it/s")
    assert second["js"]["speed"] != "0 it/s"
    assert 0 <= float(second["knowledge"]) <= 100
    shot = chrome.screenshot(tmp_path / "viewer-live.png")
    assert shot.stat().st_size > 10_000
    artifact(shot, "viewer-live.png")

    # The world's /world/markers, as RViz2 would get them: one cylinder per robot.
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from visualization_msgs.msg import Marker, MarkerArray

    from ephem_core.ros.qos import reliable

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("markers_probe", context=context)
        got: list[MarkerArray] = []
        node.create_subscription(MarkerArray, "/world/markers", got.append, reliable(2))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 20
        while not got and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert got, "no /world/markers within 20 s"
        markers = got[-1].markers
        assert markers[0].action == Marker.DELETEALL
        cylinders = [m for m in markers if m.ns == "ephem/robots" and m.type == Marker.CYLINDER]
        assert len(cylinders) == 5
        assert all(m.header.frame_id == "map" for m in cylinders)
        # Joining midway, as the markers and the viewer do: every robot's latest
        # KnowledgeState, latched, comes at once (the knowledge the markers draw).
        from ephem_core import topics
        from ephem_core.domain import innate_mask
        from ephem_core.ros import qos
        from ephem_interfaces.msg import KnowledgeState

        latest: dict[str, KnowledgeState] = {}
        names = [f"robot_{i}" for i in range(5)]
        for name in names:
            node.create_subscription(KnowledgeState, topics.knowledge_latest(name),
                                     lambda m: latest.__setitem__(m.robot, m), qos.LATCHED)
        deadline = time.monotonic() + 20
        while len(latest) < 5 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert sorted(latest) == names, "not every robot's latched knowledge came"
        assert all(latest[n].innate_mask == innate_mask(latest[n].kind) for n in names)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.subprocess
@pytest.mark.timeout(60)
def test_replay_page_plays_pauses_and_seeks(processes, browser, five_robot_bag, tmp_path, artifact):
    viewer = processes(module("ephem_analysis.view_main", "--bag", str(five_robot_bag), "--port", "0"))
    url = view_url(viewer)
    chrome = browser()
    chrome.navigate(url)
    chrome.wait_for("(window.ephemState || {}).robots === 5 && window.ephemState.frames === 151", 20)
    first = page_state(chrome)
    assert first["mode"] == "replay"
    assert first["playing"] == "true"
    # Playing: the step counter advances on its own.
    chrome.wait_for(f"window.ephemState.step > {first['step']}", 10)
    second = page_state(chrome)
    assert int(second["step"]) > int(first["step"])
    assert int(second["step"]) % 10 == 0
    # Pause (the button): the step stands still.
    chrome.evaluate("document.getElementById('play').click()")
    paused = page_state(chrome)
    assert paused["playing"] == "false"
    time.sleep(0.6)
    assert page_state(chrome)["step"] == paused["step"]
    # Seek (the slider) to frame 120: step 1200, with the curves drawn up to there.
    chrome.evaluate("(() => { const s = document.getElementById('seek'); s.value = '120';"
                    " s.dispatchEvent(new Event('input')); })()")
    sought = page_state(chrome)
    assert sought["frameIndex"] == "120"
    assert sought["step"] == "1200"
    assert sought["robots"] == "5"
    # The numbers the analysis gives for the bag: the frame of step 1200 is its row 1201.
    from ephem_analysis.bags import read_bag

    row = read_bag(five_robot_bag, sample_period=1).rows[1201]
    assert float(sought["knowledge"]) == pytest.approx(row["knowledge_pct"])
    assert int(sought["delivered"]) == row["delivered"]
    shot = chrome.screenshot(tmp_path / "viewer-replay.png")
    assert shot.stat().st_size > 10_000
    artifact(shot, "viewer-replay.png")
