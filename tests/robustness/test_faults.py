"""Faults that used to be reported as clean results (issue 15, items 1-5), on the real ROS system."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from ephem_analysis.bags import read_bag
from ephem_bringup import swarm as swarm_module
from ephem_core.cli import DRAIN_MAX, EXIT_NOT_CLEAN

from .helpers import ROOT, THREE, children_of, module, start, start_trial, stop, trial_args

STANDIN = ROOT / "tests" / "peers" / "standin_peer.py"


@pytest.mark.timeout(120)
def test_hand_started_agents_and_recorder_exit_when_the_world_ends(ros_domain, processes, tmp_path):
    """Item 1: `agents` and `record` stop by themselves when the world announces the end (no signal)."""
    bag = tmp_path / "bag"
    trial = start_trial(processes, THREE, "in_range", bag, ["0-1", "2"])
    trial.world.finish("world", 90)
    for i, agents in enumerate(trial.agents):
        agents.finish(f"agents{i}", 30)  # exit 0 without being signalled
    text = trial.recorder.finish("recorder", 30)
    assert "trial clean" in text
    result = read_bag(bag)
    assert result.clean, result.verdict
    assert result.complete, result.verdict


@pytest.mark.timeout(120)
def test_late_recorder_gives_an_incomplete_bag_and_exit_3(ros_domain, processes, tmp_path):
    """Item 1: a recorder started after step 0 holds the last step but not the first: incomplete."""
    bag = tmp_path / "late"
    common = trial_args(THREE, "in_range", 3000)
    agents = start(processes, module("ephem_agent.agents_main", *common))
    world = start(processes, module("ephem_world.world_main", *common, "--command-timeout", "60"))
    world.wait_for("progress 1000/", 60)
    # Hold the trial (the world waits for the frozen robots' commands) while the
    # recorder starts and is discovered: late, but surely before the end, however fast the machine.
    os.kill(agents.process.pid, signal.SIGSTOP)
    try:
        recorder = start(processes, module("ephem_analysis.record_main", *common, "--out", bag))
        recorder.wait_for("recorder ready", 60)
        time.sleep(3.0)  # discovery between the recorder and the (running) world
    finally:
        os.kill(agents.process.pid, signal.SIGCONT)
    world.finish("world", 90)
    agents.finish("agents", 30)
    text = recorder.finish("recorder", 30, codes=(EXIT_NOT_CLEAN,))
    assert "trial incomplete" in text
    result = read_bag(bag)
    assert not result.complete
    assert not result.clean
    assert "steps missing on /clock (0-" in result.verdict.reasons[0], result.verdict


def _child(swarm_pid: int, needle: str) -> int:
    for pid in children_of(swarm_pid):
        if needle in Path(f"/proc/{pid}/cmdline").read_text().replace("\0", " "):
            return pid
    raise AssertionError(f"no child of swarm with {needle!r}")


@pytest.mark.parametrize("victim", ["agents_main --config", "record_main"])
@pytest.mark.timeout(120)
def test_sigterm_to_a_part_mid_trial_is_not_success(ros_domain, processes, tmp_path, victim):
    """Items 2 and 3: SIGTERM to an agents process or to the recorder: swarm fails, the bag says why."""
    out = tmp_path / "run"
    swarm = start(processes, module("ephem_bringup.swarm", *trial_args(THREE, "in_range", 8000), "--out", out,
                                    "--agent-processes", "2", "--command-timeout", "2"))
    swarm.wait_for("progress 2000/", 60)
    needle = "--robots 2-2" if victim.startswith("agents") else victim
    pid = _child(swarm.process.pid, needle)
    os.kill(pid, signal.SIGTERM)
    text = swarm.finish("swarm", 90, codes=(2,))
    assert "exited with 143" in text, text
    bag = out / "in_range_trial00"
    assert (bag / "metadata.yaml").exists()  # finalised
    result = read_bag(bag)
    assert not result.clean, result.verdict
    assert not result.complete, result.verdict
    assert any(r.startswith("interrupted") for r in result.verdict.reasons), result.verdict


@pytest.mark.timeout(150)
@pytest.mark.parametrize("name", ["standin", "recorder"])
def test_wait_for_recorder_waits_for_the_recorder_node(name, ros_domain, processes, tmp_path):
    """A passive reader of every recorded topic does not stand in for the recorder, even by its name:
    the world starts on the recorder's signed ready, not on a name in the graph."""
    common = trial_args(THREE, "in_range")
    standin = start(processes, [sys.executable, str(STANDIN), "--robots", "3", "--name", name])
    standin.wait_for("standin ready", 30)
    # (agents without the gate, so the world sees every robot and then waits for the recorder alone)
    agents = start(processes, module("ephem_agent.agents_main", *common))
    world = start(processes, module("ephem_world.world_main", *common, "--wait-for-recorder"))
    world.wait_for("waiting for 1 recorder(s) to say recorder/ready", 60)
    time.sleep(2.0)  # a stand-in, discovered long ago, still does not start the trial
    assert "starting" not in world.all()
    bag = tmp_path / "bag"
    recorder = start(processes, module("ephem_analysis.record_main", *common, "--out", bag))
    world.wait_for("starting", 60)
    world.finish("world", 90)
    agents.finish("agents", 30)
    # Exit 3 is allowed, and only for the robots' own states: agents without the gate do not wait for
    # the recorder to match their writers, so states published before that match reach no recorder,
    # and the verdict says exactly that of each (never "missing": that is a loss inside the trial).
    # What the world gated on, its own topics, must all be there, and nothing perturbed.
    text = recorder.finish("recorder", 30, codes=(0, 3))
    stop(standin, "standin")
    result = read_bag(bag)
    assert result.verdict.perturbed is False, result.verdict
    before_match = ("incomplete: final knowledge state of", "incomplete: knowledge states published before the "
                    "recorder matched their writer")
    for reason in result.verdict.reasons:
        assert reason.startswith(before_match), text
        assert "missing" not in reason, text
    late = result.verdict.counts.get("matched_late", {})
    assert all(name in late for name in result.verdict.counts.get("state_gaps_before_match", {})), result.verdict
    assert result.complete == (recorder.process.returncode == 0), text


DRAINING = 10.5  # s: longer than the old 10 s kill guard, shorter than DRAIN_MAX


@pytest.mark.subprocess
@pytest.mark.slow
@pytest.mark.timeout(60)
def test_swarm_never_kills_a_recorder_draining_within_its_limit(tmp_path):
    """Item 4: swarm killed its recorder 10 s after SIGINT, the recorder's own drain limit."""
    assert swarm_module.RECORDER_GRACE > DRAIN_MAX + 5
    assert DRAINING < DRAIN_MAX
    script = tmp_path / "slow_recorder.py"
    # Exits 0 DRAINING s after SIGINT: a recorder still draining a backlog (DRAIN_MAX itself would
    # make this test a minute long; the grace's margin over DRAIN_MAX is asserted above).
    script.write_text(textwrap.dedent(f"""
        import signal, sys, time
        signal.signal(signal.SIGINT, lambda *_: (time.sleep({DRAINING}), sys.exit(0)))
        print("ready", flush=True)
        while True:
            time.sleep(0.1)
    """))
    processes = swarm_module.Processes()
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    processes.procs["recorder"] = proc
    assert proc.stdout.readline().strip() == "ready"
    processes.stop(["recorder"], timeout=swarm_module.RECORDER_GRACE)
    assert proc.returncode == 0
    assert processes.failures(finished=True) == []
