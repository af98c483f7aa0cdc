"""Packets lost below DDS are repaired by DDS: a trial over a lossy cable equals inproc, and is clean.

Two hosts (network namespaces, scripts/netns-up): world, recorder and robots
0-4 on one, robots 5-9 on the other, so every knowledge message crosses the
cable. A kernel rule on each side (scripts/netns-loss) drops a fraction of
the UDP packets that arrive over it, discovery and data alike. The lockstep
topics are reliable (ephem_core.ros.qos): DDS resends what was lost, and no
barrier ever gives up.
"""

from __future__ import annotations

import subprocess

import pytest

from ephem_analysis.bags import read_bag

from .helpers import DEMO, SCRIPTS, Trial, finish_trial, inproc, module, on, start, trial_args

ITERATIONS = 300  # one graft crosses the cable (inproc), and each host drops packets in every run
LOSS = 5  # % of the packets arriving on each host over the cable


def loss(host: str, what: str) -> str:
    done = subprocess.run([str(SCRIPTS / "netns-loss"), host, what], capture_output=True, text=True, timeout=300)
    if done.returncode != 0:
        pytest.skip(f"cannot drop packets in a network namespace here: {(done.stderr or done.stdout).strip()[-300:]}")
    return done.stdout


@pytest.mark.slow
@pytest.mark.timeout(240)
@pytest.mark.parametrize("transport", ["batch", "per-robot"])
def test_a_trial_over_a_lossy_cable_equals_inproc(ros_domain, processes, tmp_path, hosts, transport):
    here, there = hosts
    spec, rows, _ = inproc(DEMO, "demo", ITERATIONS)
    assert rows[-1]["grafted"] > 0  # knowledge is exchanged
    for host in hosts:
        loss(host, str(LOSS))
    common = [*trial_args(DEMO, "demo", ITERATIONS), "--transport", transport]
    bag = tmp_path / "bag"
    trial = Trial()
    trial.recorder = start(processes, list(on(here)) + module("ephem_analysis.record_main", *common[:-2], "--out",
                                                              bag))
    trial.recorder.wait_for("recorder ready", 60)
    for host, robots in ((here, "0-4"), (there, "5-9")):
        trial.agents.append(start(processes, list(on(host)) + module(
            "ephem_agent.agents_main", *common, "--robots", robots, "--wait-for-recorder")))
    trial.world = start(processes, list(on(here)) + module("ephem_world.world_main", *common, "--wait-for-recorder"))
    finish_trial(trial, 200)
    dropped = [int(loss(host, "show").split()[-1]) for host in hosts]
    result = read_bag(bag)
    assert result.rows == rows
    assert result.clean, result.verdict
    logs = "".join(agents.all() for agents in trial.agents)
    assert "going on without the rest" not in logs  # no barrier gave up: DDS repaired every loss
    assert min(dropped) > 0, dropped  # and there were losses to repair, on both sides
    print(f"\nLOSS {LOSS} %: packets dropped {dropped}; ROS rows == inproc rows ({len(rows)} rows)")
