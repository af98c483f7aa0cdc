"""Every wait for a trial has an end, and says why it ended (issue 29), on the real ROS graph.

Each process of a trial waits for the other side of it: the world for its robots (``--start-timeout``),
agents, recorder and viewer for the world (``--world-timeout``, by the matches of the world's
status writer). Giving up is exit status 1 and one line naming what was waited for, on which domain.
"""

from __future__ import annotations

import json
import signal

import pytest

from ephem_analysis.bags.reader import read_info
from entry_points import run_entry_point

from .helpers import THREE, module, start, trial_args

WAIT = "2"  # s: nothing these tests wait for can come, so the bound alone decides, however fast the machine


def recorded_verdict(bag) -> dict:
    """The verdict the recorder sealed into a bag that holds no step (read_bag refuses such a bag)."""
    return json.loads(read_info(bag)["integrity"])


@pytest.mark.timeout(120)
def test_a_recorder_started_after_the_world_has_gone_gives_up_with_its_line(ros_domain, processes, tmp_path):
    common = trial_args(THREE, "in_range", 200)
    agents = start(processes, module("ephem_agent.agents_main", *common))
    world = start(processes, module("ephem_world.world_main", *common))
    world.finish("world", 90)
    agents.finish("agents", 30)
    bag = tmp_path / "bag"
    recorder = start(processes, module("ephem_analysis.record_main", *common, "--out", bag, "--world-timeout", WAIT))
    text = recorder.finish("recorder", 30, codes=(1,))
    assert f"record: no world on domain {ros_domain.domain_id} after {WAIT} s" in text, text
    verdict = recorded_verdict(bag)  # sealed, and saying why it holds nothing
    assert not verdict["complete"], verdict
    assert verdict["perturbed"], verdict
    assert f"interrupted: no world on domain {ros_domain.domain_id} after {WAIT} s" in verdict["reasons"]


@pytest.mark.timeout(120)
def test_agents_and_viewer_without_a_world_give_up_with_their_line(ros_domain, processes):
    common = trial_args(THREE, "in_range", 200)
    agents = start(processes, module("ephem_agent.agents_main", *common, "--world-timeout", WAIT))
    viewer = start(processes, module("ephem_analysis.view_main", *common, "--port", "0", "--world-timeout", WAIT))
    line = f"no world on domain {ros_domain.domain_id} after {WAIT} s"
    assert f"agents: {line}" in agents.finish("agents", 30, codes=(1,))
    assert f"view: {line}" in viewer.finish("viewer", 30, codes=(1,))


@pytest.mark.timeout(120)
def test_a_world_whose_robots_never_come_gives_up_with_its_line(ros_domain, processes):
    world = start(processes, module("ephem_world.world_main", *trial_args(THREE, "in_range", 200),
                                    "--start-timeout", WAIT))
    text = world.finish("world", 60, codes=(1,))
    assert f"world: robots did not connect on domain {ros_domain.domain_id} within {WAIT} s" in text, text


@pytest.mark.timeout(120)
def test_a_world_that_leaves_without_the_end_ends_agents_and_recorder(ros_domain, processes, tmp_path):
    """A world stopped before step 0 (its robots never all came): the others see it leave, and say so."""
    common = trial_args(THREE, "in_range", 200)
    bag = tmp_path / "bag"
    recorder = start(processes, module("ephem_analysis.record_main", *common, "--out", bag))
    agents = start(processes, module("ephem_agent.agents_main", *common, "--robots", "0-1"))
    world = start(processes, module("ephem_world.world_main", *common))
    found = f"found the world on domain {ros_domain.domain_id}"
    recorder.wait_for(found, 60)
    agents.wait_for(found, 60)
    world.process.send_signal(signal.SIGTERM)
    world.finish("world", 30, codes=(130,))
    left = f"the world on domain {ros_domain.domain_id} left without announcing the end of the trial"
    assert f"agents: {left}" in agents.finish("agents", 30, codes=(1,))
    assert f"record: {left}" in recorder.finish("recorder", 30, codes=(1,))
    assert f"interrupted: {left}" in recorded_verdict(bag)["reasons"]


@pytest.mark.parametrize("program", ["ephem_agent.agents_main", "ephem_analysis.record_main"])
def test_a_bad_world_timeout_is_named(program, tmp_path):
    args = [*trial_args(THREE, "in_range", 10), "--world-timeout", "nan"]
    if program.endswith("record_main"):
        args += ["--out", str(tmp_path / "bag")]
    done = run_entry_point(program, args)  # main(argv), in this process
    assert done.returncode == 2
    assert "--world-timeout: must be a finite number of seconds > 0" in done.stderr
