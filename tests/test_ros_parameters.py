"""ROS parameters mean what ``--set`` means (issue 16): ``-p``, ``--param`` and ``--params-file``.

An unknown parameter is refused with an error, never ignored.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from ephem_core.cli import split_ros_args
from ephem_core.config import load_experiment
from ephem_core.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
THREE = str(ROOT / "tests" / "data" / "three_robots.yaml")


def test_parameters_become_set_options_and_the_rest_goes_to_rclpy(tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text("/**:\n  ros__parameters:\n    brain:\n      memory_duration: 700\n"
                      "    world.target_counts: [3, 3, 3, 3]\n")
    own, ros = split_ros_args(["--config", THREE, "--set", "brain.comm_range=1.5", "--ros-args", "-p",
                               "brain.query_timeout:=40", "-r", "__ns:=/a", "--param", "trial.robots.I:=4",
                               "--params-file", str(params), "--log-level", "warn"])
    assert own == ["--config", THREE, "--set", "brain.comm_range=1.5", "--set", "brain.query_timeout=40",
                   "--set", "trial.robots.I=4", "--set", "brain.memory_duration=700",
                   "--set", "world.target_counts=[3, 3, 3, 3]"]
    assert ros == ["--ros-args", "-r", "__ns:=/a", "--log-level", "warn"]
    assert split_ros_args(["--config", THREE]) == (["--config", THREE], [])


def test_a_parameter_means_what_set_means():
    own, _ = split_ros_args(["--ros-args", "-p", "brain.memory_duration:=700", "-p", "world.dt:=0.02"])
    texts = [own[i + 1] for i in range(0, len(own), 2)]
    by_param = load_experiment(THREE, texts).spec(None, 0, None)
    by_set = load_experiment(THREE, ["brain.memory_duration=700", "world.dt=0.02"]).spec(None, 0, None)
    assert by_param.to_dict() == by_set.to_dict()
    assert by_param.brain.memory_duration == 700 and by_param.world.dt == 0.02


@pytest.mark.parametrize("tail, needle", [
    (["-p", "brain.comm_range"], "expected KEY:=VALUE"),
    (["--params-file"], "needs a value"),
    (["--params-file", "/no/such/file.yaml"], "--params-file /no/such/file.yaml: no such config file"),
])
def test_malformed_parameters_are_config_errors(tail, needle):
    with pytest.raises(ConfigError, match=needle):
        split_ros_args(["--ros-args", *tail])


@pytest.mark.parametrize("module", ["ephem_world.world_main", "ephem_agent.agents_main"])
def test_an_unknown_parameter_is_refused(module):
    out = subprocess.run([sys.executable, "-m", module, "--config", THREE, "--ros-args", "-p",
                          "brain.memory_duraton:=5"], capture_output=True, text=True, timeout=60,
                         env=dict(os.environ), stdin=subprocess.DEVNULL)
    assert out.returncode == 2, out.stderr
    assert out.stderr.startswith(f"{module.split('.')[1].removesuffix('_main')}: ") and "memory_duraton" in out.stderr and "memory_duration" in out.stderr
    assert "Traceback" not in out.stderr


def test_the_world_node_declares_its_effective_config(ros_domain):
    """``ros2 param get /world brain.comm_range`` gives what the trial runs with, and it is read-only."""
    code = (
        "import rclpy\n"
        "from ephem_core.config import load_experiment\n"
        "from ephem_world.world_node import WorldNode\n"
        f"spec = load_experiment({THREE!r}, ['brain.comm_range=1.5']).spec(None, 0, None)\n"
        "rclpy.init()\n"
        "node = WorldNode(spec)\n"
        "print(node.get_parameter('brain.comm_range').value, node.get_parameter('world.target_counts').value.tolist()"
        " if hasattr(node.get_parameter('world.target_counts').value, 'tolist')"
        " else list(node.get_parameter('world.target_counts').value), node.get_parameter('trial').value)\n"
        "from rclpy.parameter import Parameter\n"
        "print(node.set_parameters([Parameter('brain.comm_range', value=9.0)])[0].successful)\n"
        "node.destroy_node(); rclpy.shutdown()\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         env=ros_domain.env, stdin=subprocess.DEVNULL)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[:2] == ["1.5 [3, 3, 3, 3] 0", "False"]
