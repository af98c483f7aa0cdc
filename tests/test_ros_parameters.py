"""ROS parameters mean what ``--set`` means (issue 16): ``-p``, ``--param`` and ``--params-file``.

An unknown parameter is refused with an error, never ignored.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from ephem_core.cli import split_ros_args
from ephem_core.config import load_experiment
from ephem_core.errors import ConfigError
from entry_points import run_entry_point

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
    assert by_param.brain.memory_duration == 700
    assert by_param.world.dt == 0.02


@pytest.mark.parametrize(("tail", "needle"), [
    (["-p", "brain.comm_range"], "expected KEY:=VALUE"),
    (["--params-file"], "needs a value"),
    (["--params-file", "/no/such/file.yaml"], "--params-file /no/such/file.yaml: no such config file"),
])
def test_malformed_parameters_are_config_errors(tail, needle):
    with pytest.raises(ConfigError, match=needle):
        split_ros_args(["--ros-args", *tail])


def test_standard_node_parameters_and_rcl_options_go_to_rclpy(tmp_path):
    own, ros = split_ros_args(["--config", THREE, "--ros-args", "-p", "use_sim_time:=true", "--param",
                               "qos_overrides./clock.publisher.depth:=5", "-e", "/enclave", "--disable-rosout-logs",
                               "--", "--iterations", "9"])
    assert own == ["--config", THREE, "--iterations", "9"]  # -- ends the ROS arguments
    assert ros == ["--ros-args", "-p", "use_sim_time:=true", "--param", "qos_overrides./clock.publisher.depth:=5",
                   "-e", "/enclave", "--disable-rosout-logs"]
    params = tmp_path / "params.yaml"
    params.write_text("world:\n  ros__parameters:\n    use_sim_time: true\n    brain: {comm_range: 2.0}\n")
    own, ros = split_ros_args(["--ros-args", "--params-file", str(params)])
    assert own == ["--set", "brain.comm_range=2.0"]
    assert ros[:2] == ["--ros-args", "--params-file"]
    assert Path(ros[2]).read_text() == '{"/**": {"ros__parameters": {"use_sim_time": true}}}'


@pytest.mark.parametrize(("tail", "needle"), [
    (["--set", "brain.comm_range=2"], "--ros-args: '--set' is not a ROS argument"),
    (["--iterations", "5"], "--ros-args: '--iterations' is not a ROS argument"),
    (["-p", "brain.comm_rang:=1"], "--ros-args -p brain.comm_rang:=1: unknown parameter 'brain.comm_rang'; did you "
                                   "mean 'brain.comm_range'?"),
    (["--param", "brain.comm_range:=far"], "--ros-args --param brain.comm_range:=far: must be a number"),
])
def test_ros_argument_errors_name_the_option_as_given(tail, needle):
    with pytest.raises(ConfigError) as caught:
        split_ros_args(["--config", THREE, "--ros-args", *tail])
    assert str(caught.value).startswith(needle)
    assert "--set" not in str(caught.value).removeprefix(needle[:14])


def test_a_params_file_error_names_the_file_and_key(tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text("/**:\n  ros__parameters:\n    brain: {memory_size: many}\n")
    with pytest.raises(ConfigError) as caught:
        split_ros_args(["--ros-args", "--params-file", str(params)])
    assert str(caught.value).startswith(f"--params-file {params}: brain.memory_size: ")
    assert "--set" not in str(
        caught.value)


@pytest.mark.parametrize("module", ["ephem_world.world_main", "ephem_agent.agents_main",
                                    "ephem_analysis.record_main", "ephem_analysis.view_main"])
def test_every_ros_entry_point_refuses_an_option_after_ros_args(module):
    import importlib

    main = importlib.import_module(module).main
    with pytest.raises(ConfigError, match="'--robots' is not a ROS argument"):
        main(["--config", THREE, "--ros-args", "--robots", "0-2"])


def test_declared_parameters_are_the_config_keys_and_take_a_p_back():
    import json

    from ephem_core.config.overrides import all_keys
    from ephem_core.ros.params import config_parameters

    spec = load_experiment(THREE, ["brain.comm_range=1.5"]).spec(None, 2, None)
    parameters = config_parameters(spec.to_dict())
    assert parameters["trial.iterations"] == spec.iterations
    assert "iterations" not in parameters
    assert (parameters["run.trial"], parameters["run.seed"], parameters["trial.base_seed"]) == (2, spec.seed,
                                                                                                spec.seed - 2)
    settings = {k: v for k, v in parameters.items() if not k.startswith("run.")}
    assert set(settings) <= set(all_keys())
    texts = [f"{k}:={v if isinstance(v, str) else json.dumps(v)}" for k, v in settings.items()]
    own, _ = split_ros_args(["--ros-args", *[a for t in texts for a in ("-p", t)]])
    again = load_experiment(THREE, own[1::2]).spec(None, 2, None)
    assert again.to_dict() == spec.to_dict()  # what ros2 param get shows, given back with -p, is the same trial


@pytest.mark.parametrize("module", ["ephem_world.world_main", "ephem_agent.agents_main"])
def test_an_unknown_parameter_is_refused(module):
    out = run_entry_point(module, ["--config", THREE, "--ros-args", "-p", "brain.memory_duraton:=5"])
    assert out.returncode == 2, out.stderr
    assert out.stderr.startswith(f"{module.split('.')[1].removesuffix('_main')}: ")
    assert "memory_duraton" in out.stderr
    assert "memory_duration" in out.stderr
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
        " else list(node.get_parameter('world.target_counts').value), node.get_parameter('run.trial').value,"
        " node.get_parameter('trial.iterations').value)\n"
        "from rclpy.parameter import Parameter\n"
        "print(node.set_parameters([Parameter('brain.comm_range', value=9.0)])[0].successful)\n"
        "node.destroy_node(); rclpy.shutdown()\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         env=ros_domain.env, stdin=subprocess.DEVNULL)
    assert out.returncode == 0, out.stderr
    iterations = load_experiment(THREE).spec(None, 0, None).iterations
    assert out.stdout.split("\n")[:2] == [f"1.5 [3, 3, 3, 3] 0 {iterations}", "False"]
