"""One ephem trial as ``swarm`` lays it out: the recorder, the agents processes, then the world.

    ros2 launch ephem_bringup swarm.launch.py config:=demo out:=runs/x/bag
    ros2 launch ephem_bringup swarm.launch.py config:=study condition:=T1K trial:=3 agent_processes:=2 out:=bag

Every process reads the same experiment (``config``: a path, or the name of
an installed one) and trial, and gets a fresh trial key in its environment
(``EPHEM_TRIAL_KEY``, docs/robustness.md). The recorder starts first and the
world waits for it (``--wait-for-recorder``), so the bag holds every step;
without ``out`` nothing is recorded. The trial runs on the shell's
``ROS_DOMAIN_ID``. ``swarm`` does the same, and also supervises the processes
and reports the trial's figures; this file is for a ROS install's tools.
"""

from __future__ import annotations

import secrets

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

ARGUMENTS = {
    "config": ("demo", "experiment YAML file, or the name of an installed one (demo, study, modes)"),
    "condition": ("", "condition of the experiment (empty: its first)"),
    "trial": ("0", "0-based trial index; seed = base_seed + trial"),
    "iterations": ("", "iterations of the trial (empty: the config's)"),
    "agent_processes": ("1", "agents processes the robots are split over"),
    "transport": ("batch", "observations and commands: batch or per-robot"),
    "out": ("", "bag folder the recorder writes (empty: no recorder)"),
    "storage": ("mcap", "bag storage: mcap or sqlite3"),
}


def _trial_arguments(context) -> list[str]:
    value = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    arguments = ["--config", value["config"], "--trial", value["trial"]]
    if value["condition"]:
        arguments += ["--condition", value["condition"]]
    if value["iterations"]:
        arguments += ["--iterations", value["iterations"]]
    return arguments


def _robot_ranges(context) -> list[str]:
    """The robots of each agents process, split as swarm splits them."""
    from ephem_bringup.swarm import split_robots
    from ephem_core.cli import find_config
    from ephem_core.config import load_experiment

    config = LaunchConfiguration("config").perform(context)
    condition = LaunchConfiguration("condition").perform(context) or None
    spec = load_experiment(find_config(config)).spec(condition, 0)
    return split_robots(len(spec.kinds), int(LaunchConfiguration("agent_processes").perform(context)))


# No node name is given to a Node action: launch_ros would remap __node for the whole
# process, and an agents process hosts one node per robot (robot_0, robot_1, ...).
def _processes(context, *args, **kwargs):
    trial = _trial_arguments(context)
    transport = LaunchConfiguration("transport").perform(context)
    out = LaunchConfiguration("out").perform(context)
    recording = ["--wait-for-recorder"] if out else []
    actions = []
    if out:
        actions.append(Node(package="ephem_analysis", executable="record", output="screen",
                            arguments=[*trial, "--out", out, "--storage",
                                       LaunchConfiguration("storage").perform(context)]))
    for robots in _robot_ranges(context):
        actions.append(Node(package="ephem_agent", executable="agents", output="screen",
                            arguments=[*trial, "--robots", robots, "--transport", transport, *recording]))
    actions.append(Node(package="ephem_world", executable="world", output="screen",
                        arguments=[*trial, "--transport", transport, *recording]))
    return actions


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=text)
          for name, (default, text) in ARGUMENTS.items()),
        # One fresh key for this trial's processes, in their environment only (never on a command line).
        SetEnvironmentVariable("EPHEM_TRIAL_KEY", secrets.token_hex(32)),
        OpaqueFunction(function=_processes),
    ])
