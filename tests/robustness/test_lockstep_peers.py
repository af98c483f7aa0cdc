"""world --lockstep-peer NODE (docs/lockstep.md, "Lockstep peers"): the world waits for a peer at every step."""

from __future__ import annotations

import json
import sys

import pytest

from ephem_analysis.bags import read_bag
from entry_points import run_entry_point

from .helpers import ROOT, THREE, inproc, module, start, start_trial, stop, trial_args

PEER = ROOT / "tests" / "peers" / "step_peer.py"
ITERATIONS = 300


def peer_result(output) -> dict:
    line = next(line for line in stop(output, "peer").splitlines() if line.startswith("RESULT "))
    return json.loads(line.removeprefix("RESULT "))


def run_with_peer(processes, tmp_path, *peer_args: str, command_timeout: str = "30"):
    spec, rows, _ = inproc(THREE, "in_range", ITERATIONS)
    peer = start(processes, [sys.executable, str(PEER), "--dt", str(spec.world.dt), "--iterations",
                             str(ITERATIONS), *peer_args])
    bag = tmp_path / "bag"
    trial = start_trial(processes, THREE, "in_range", bag, ["0-2"], iterations=ITERATIONS,
                        world_extra=("--command-timeout", command_timeout, "--lockstep-peer", "watcher"))
    world = trial.world.finish("world", 120)
    trial.recorder.finish("recorder", 60)
    for i, agents in enumerate(trial.agents):
        agents.finish(f"agents{i}", 60)
    return rows, read_bag(bag), peer_result(peer), world


@pytest.mark.timeout(180)
def test_a_peer_that_acknowledges_every_step_sees_them_all_and_changes_nothing(ros_domain, processes, tmp_path):
    rows, result, peer, _ = run_with_peer(processes, tmp_path)
    assert peer == {"steps": [0, ITERATIONS - 1], "heard": ITERATIONS, "acked": ITERATIONS - 1}, peer
    assert result.clean, result.verdict
    assert result.rows == rows  # the same trial as inproc


@pytest.mark.timeout(180)
def test_a_peer_that_stops_acknowledging_marks_the_trial_perturbed(ros_domain, processes, tmp_path):
    rows, result, peer, world = run_with_peer(processes, tmp_path, "--stop-at", "100", command_timeout="1")
    assert peer["acked"] == 99, peer  # not waited for after its deadline
    assert peer["heard"] == ITERATIONS, peer
    assert result.complete, result.verdict
    assert result.verdict.status == "perturbed", result.verdict
    assert "lockstep peers missing: 1 (watcher at step 100)" in result.verdict.reasons, result.verdict
    assert "lockstep peer watcher did not acknowledge step 100" in world
    assert result.rows == rows  # the robots' trial itself went on unchanged


@pytest.mark.timeout(120)
def test_a_world_whose_peer_never_comes_does_not_start(ros_domain, processes):
    agents = start(processes, module("ephem_agent.agents_main", *trial_args(THREE, "in_range", 50), "--robots", "0-2"))
    world = start(processes, module("ephem_world.world_main", *trial_args(THREE, "in_range", 50),
                                    "--start-timeout", "5", "--lockstep-peer", "nobody"))
    out = world.finish("world", 60, codes=(1,))
    assert f"world: lockstep peers nobody did not connect on domain {ros_domain.domain_id} within 5 s" in out, out
    # The agents then see the world leave without an end, and say so (exit 1), within their grace.
    text = agents.finish("agents", 30, codes=(1,))
    assert f"agents: the world on domain {ros_domain.domain_id} left without announcing the end of the trial" in text


def test_bad_peer_names_fail_with_one_clear_line():
    for name, message in (("1x", "expected a ROS node name"), ("world", "the name of a node of the trial itself"),
                          ("robot_2", "the name of a node of the trial itself")):
        for program in ("ephem_world.world_main", "ephem_bringup.swarm"):
            done = run_entry_point(program, [*trial_args(THREE, "in_range", 10), "--lockstep-peer", name])
            assert done.returncode == 2, (program, done.stdout, done.stderr)
            lines = done.stderr.strip().splitlines()
            prefix = {"ephem_world.world_main": "world", "ephem_bringup.swarm": "swarm"}[program]
            assert len(lines) == 1, lines
            assert lines[0].startswith(f"{prefix}: --lockstep-peer"), lines
            assert message in lines[0], lines
