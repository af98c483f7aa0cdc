"""``--set`` on the entry points: sweep (inproc, resume) and swarm (every ROS process gets the overrides)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from ephem_analysis.bags import read_bag, read_info
from ephem_bringup.engine import run_trial
from ephem_core.config import load_experiment
from entry_points import run_entry_point

ROOT = Path(__file__).resolve().parents[2]
THREE = ROOT / "tests" / "data" / "three_robots.yaml"
SETS = ["--set", "trial.iterations=300", "--set", "brain.comm_range=40", "--set", "world.target_counts=[2, 2, 2, 2]"]
OVERRIDES = ["trial.iterations=300", "brain.comm_range=40", "world.target_counts=[2, 2, 2, 2]"]


def run(args: list[str], timeout: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


@pytest.mark.subprocess
@pytest.mark.timeout(180)
def test_sweep_set_reaches_the_bags_and_guards_resume(tmp_path):
    out = tmp_path / "run"
    done = run(["ephem_bringup.sweep", str(THREE), "--out", str(out), "--conditions", "in_range", "--no-analysis",
                *SETS], 120)
    assert done.returncode == 0, done.stderr
    bag = out / "in_range" / "in_range_trial00"
    spec = read_info(bag)["spec"]
    assert (spec["iterations"], spec["brain"]["comm_range"], spec["world"]["target_counts"]) == (300, 40.0, [2, 2, 2, 2])
    wanted = load_experiment(THREE, OVERRIDES).spec("in_range", 0)
    assert read_bag(bag).rows == run_trial(wanted)
    # The same command resumes (nothing to do); other overrides are other settings, refused.
    again = run(["ephem_bringup.sweep", str(THREE), "--out", str(out), "--conditions", "in_range", "--no-analysis",
                 *SETS], 120)
    assert again.returncode == 0, again.stderr
    assert "1 already done" in again.stderr, again.stderr
    other = run(["ephem_bringup.sweep", str(THREE), "--out", str(out), "--conditions", "in_range", "--no-analysis",
                 *SETS, "--set", "brain.comm_range=30"], 120)
    assert other.returncode == 2, other.stderr
    assert "brain.comm_range: 40.0 in the bag, 30.0 now" in other.stderr, other.stderr
    typo = run(["ephem_bringup.sweep", str(THREE), "--out", str(out), "--set", "brain.comm_rang=3"], 60)
    lines = [line for line in typo.stderr.splitlines() if line.strip()]
    assert typo.returncode == 2, typo.stderr
    assert len(lines) == 1, typo.stderr
    assert "did you mean 'brain.comm_range'?" in lines[0], typo.stderr


@pytest.mark.timeout(180)
def test_swarm_passes_set_to_every_process(ros_domain, processes, tmp_path):
    """Recorder, agents and world all apply the overrides: the bag equals the inproc trial with them."""
    swarm = processes([sys.executable, "-m", "ephem_bringup.swarm", "--config", str(THREE), "--condition",
                       "out_of_range", "--out", str(tmp_path), *SETS])
    out, err = swarm.communicate(timeout=150)
    assert swarm.returncode == 0, out + err
    bag = tmp_path / "out_of_range_trial00"
    spec = read_info(bag)["spec"]
    assert (spec["iterations"], spec["brain"]["comm_range"]) == (300, 40.0)  # --set wins over the condition's 0.05
    rows = read_bag(bag).rows
    assert rows == run_trial(load_experiment(THREE, OVERRIDES).spec("out_of_range", 0))
    assert rows[-1]["responses_sent"] > 0  # in range now: the override reached the brains


@pytest.mark.timeout(120)
@pytest.mark.parametrize("entry", ["ephem_world.world_main", "ephem_agent.agents_main"])
def test_world_and_agents_refuse_unknown_ros_parameters(entry, tmp_path):
    """``-p`` and ``--params-file`` are the model's keys; anything else is one error line, exit 2, before ROS starts."""
    params = tmp_path / "params.yaml"
    params.write_text("/**:\n  ros__parameters:\n    brain: {memory_sise: 2}\n")
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)  # never written: reading it as a params file must not wait
    for ros_args, fragment in ((["-p", "brain.comm_rang:=1"], "did you mean 'brain.comm_range'?"),
                               (["--params-file", str(params)], "did you mean 'brain.memory_size'?"),
                               (["--params-file", str(fifo)], "not a regular file (a FIFO)"),
                               (["-p", "max_speed:=2"], "unknown section 'max_speed'")):
        done = run_entry_point(entry, ["--config", str(THREE), "--ros-args", *ros_args])  # main(argv), here
        lines = [line for line in (done.stdout + done.stderr).splitlines() if line.startswith(entry.split(".")[1].removesuffix("_main") + ":")]
        assert done.returncode == 2, done.stdout + done.stderr
        assert len(lines) == 1, done.stdout + done.stderr
        assert fragment in lines[0], done.stdout + done.stderr
