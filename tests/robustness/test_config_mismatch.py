"""One trial, one config (issue 27, 1): a process started with another configuration refuses to start.

Before, ``agents --set brain.comm_range=1.5`` beside a world and recorder at the default gave a bag
called clean, recording the default, with the results of the 1.5 run. Now the world publishes its
effective configuration and its fingerprint (latched, signed) before step 0; agents and recorder
compare them with their own and exit 1 naming the keys that differ; the bag records the world's
fingerprint and the verdict checks it.
"""

from __future__ import annotations

import pytest

from ephem_analysis.bags import BagError, read_bag
from ephem_core.config.fingerprint import differences, fingerprint

from .helpers import DEMO, finish_trial, module, start, start_trial, trial_args

pytestmark = pytest.mark.ros

START = 8  # s the world waits for its robots: the refusing ones never connect


def bag_is_complete(bag) -> bool:
    """Whether the bag reads as complete; a bag refused before step 0 holds no /clock (read_bag says so)."""
    try:
        return read_bag(bag).complete
    except BagError as error:
        if "bag holds no /clock message" not in str(error):
            raise
        return False


def test_the_differences_are_named():
    world = {"experiment": "a", "brain": {"comm_range": 3.0, "memory_size": 4}, "iterations": 10}
    mine = {"experiment": "b", "brain": {"comm_range": 1.5, "memory_size": 4}, "iterations": 10}
    assert differences(world, mine) == "brain.comm_range (world 3.0, here 1.5)"
    assert fingerprint(world) != fingerprint(mine)
    assert fingerprint(world) == fingerprint({**world, "experiment": "another file"})  # names are not settings


@pytest.mark.parametrize("process", ["agents", "recorder"])
def test_a_process_with_another_config_refuses_to_start(ros_domain, processes, tmp_path, process):
    common = trial_args(DEMO, "demo", 50)
    other = ("--set", "brain.comm_range=1.5")
    agents_extra = other if process == "agents" else ()
    bag = tmp_path / "bag"
    refusing = None
    waiting = ()  # with a recorder, the world waits for it: the trial cannot end before it is matched
    if process == "recorder":
        waiting = ("--wait-for-recorder",)
        refusing = start(processes, module("ephem_analysis.record_main", *common, "--out", bag, *other))
        refusing.wait_for("recorder ready", 60)
    agents = start(processes, module("ephem_agent.agents_main", *common, "--robots", "0-9", *agents_extra, *waiting))
    refusing = refusing or agents
    world = start(processes, module("ephem_world.world_main", *common, "--start-timeout", str(START), *waiting))
    text = refusing.finish(process, 60 + START, codes=(1,))
    prefix = "agents: " if process == "agents" else "record: "
    line = next((line for line in text.splitlines() if line.startswith(prefix + "the world")), text)
    assert "runs another configuration than this process: brain.comm_range (world " in line, line
    assert "here 1.5)" in line, line
    if process == "recorder":  # refused at once (the world waits for it to hold the configuration)
        assert "interrupted: the world on domain" in text  # the bag is sealed with why
        assert not bag_is_complete(bag)
    world.process.kill()


def test_a_clean_trial_records_the_worlds_fingerprint(ros_domain, processes, tmp_path):
    bag = tmp_path / "bag"
    trial = start_trial(processes, DEMO, "demo", bag, ["0-9"], 100)
    finish_trial(trial, 120)
    result = read_bag(bag)
    assert result.info["world_config"] == fingerprint(result.spec)
    assert result.complete, result.verdict
    assert not result.verdict.perturbed, result.verdict
