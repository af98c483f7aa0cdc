"""Shared command-line plumbing: trial arguments and clean failures for user errors."""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ephem_core.errors import ConfigError, EphemError

if TYPE_CHECKING:
    from ephem_core.config.trial import TrialSpec

# Lockstep timeouts, in wall-clock seconds. Either one firing makes a run
# depart from the deterministic protocol (a robot treated as idle, or a step
# ticked without all its messages), so they are for dead robots and links,
# not for a slow machine: generous by default, logged when they fire.
COMMAND_TIMEOUT = 10.0  # world: wait this long for a robot's command


def barrier_timeout(command_timeout: float) -> float:
    """A robot's wait for a step's knowledge messages, from the world's wait for its command: half of it.

    The barrier must give up first: a robot still waiting when the world's
    timeout fires is declared missing, a worse outcome than a step taken
    without a lost message (both are reported).
    """
    return command_timeout / 2


def check_barrier_timeout(barrier: float, command: float) -> None:
    """A ConfigError unless the barrier timeout is positive and below the command timeout."""
    positive_seconds(barrier, "--barrier-timeout")
    if barrier >= command:
        raise ConfigError(f"--barrier-timeout {barrier:g} must be below --command-timeout {command:g}: "
                          "the world would declare the robots missing first")


BARRIER_TIMEOUT = barrier_timeout(COMMAND_TIMEOUT)  # the agents' default, for the world's default
# The recorder, once stopped (the end of the trial or a signal), goes on taking
# messages off the wire until none came for DRAIN_IDLE s, for DRAIN_MAX s at
# most; swarm waits that long plus a margin before it would ever SIGKILL it.
# The drain ends as soon as the wire is quiet, so the bound only matters for a
# recorder far behind: under a flood on a loaded 2-core machine one was still
# 26 steps behind after 10 s (its bag then, rightly, incomplete). A minute
# covers a starved recorder without hiding a dead one for long.
DRAIN_IDLE = 0.5
DRAIN_MAX = 60.0
# World and agents, at the end, wait this long at most for the recorder's DDS
# acknowledgements of their last messages before their writers (and anything
# unacknowledged) die; a recorder that already left never sends them. As long
# as the recorder's own drain: a writer that left while the recorder was still
# entitled to take its last samples lost them (the flood test under
# `make test-stress`: every robot's final state, with 10 s here while the
# recorder, behind 200 000 refusal states, drained within its 60 s).
ACK_WAIT = DRAIN_MAX
SIGNAL_DRAIN = 1.0  # s: the drain after a signal that came before the trial's end
# Seconds a process waits for the other side of its trial to appear before it gives up with one line
# naming what it waited for: the world for robots to connect, everyone else for the world. DDS
# discovery grows with the number of nodes (about 6 s at N = 200 and minutes at N = 1000,
# docs/performance.md), so the bound does too.
START_WAIT_BASE = 60.0
START_WAIT_PER_ROBOT = 0.5


def start_wait(robots: int, given: float | None = None) -> float:
    """The start-up bound, in seconds, for a trial of ``robots`` robots: ``given``, or else the default."""
    return given if given is not None else START_WAIT_BASE + START_WAIT_PER_ROBOT * robots


def add_world_timeout_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--world-timeout", type=float, default=None, metavar="SECONDS",
                        help=f"seconds to wait for the world of the trial to appear on the domain before giving up "
                             f"with exit status 1 (default: {START_WAIT_BASE:g} + {START_WAIT_PER_ROBOT:g} per robot)")


def add_recorder_arguments(parser: argparse.ArgumentParser, waits_for: str) -> None:
    """``--wait-for-recorder`` (do not start until ``waits_for``) and ``--recorders``."""
    parser.add_argument("--wait-for-recorder", action="store_true",
                        help=f"do not start until {waits_for} (default: start at once)")
    parser.add_argument("--recorders", type=int, default=1,
                        help="with --wait-for-recorder: how many recorders to wait for (default 1)")


def trial_key_from_env(prog: str, doing: str = "running") -> bytes | None:
    """The trial's key (``EPHEM_TRIAL_KEY``); None, said on stderr, runs unauthenticated (docs/robustness.md)."""
    from ephem_core import trial_key

    key = trial_key.key_from_env()
    if key is None:
        print(f"{prog}: no {trial_key.KEY_ENV}: {doing} unauthenticated", file=sys.stderr, flush=True)
    return key


# Exit codes (docs/robustness.md): 2 a user error (one `PROGRAM:` line) or a failed
# part; 3 the trial ran but is not clean (perturbed, or its bag incomplete);
# 128 + signal number for a process stopped by a signal before the trial's end.
EXIT_USAGE = 2
EXIT_NOT_CLEAN = 3
# A process whose nodes' teardown hung (in Fast DDS, after its part of the trial was done) is ended by
# its own watchdog's SIGALRM (ephem_core.ros.spin): what subprocess reports then (a shell says 142).
TEARDOWN_HUNG = -int(signal.SIGALRM)
NAME_MAX = 255  # bytes in one file name (Linux file systems)


# The ROS habits of a trial's processes, in every --help that takes trial arguments.
TRIAL_HELP = (
    "A trial by hand: on one ROS_DOMAIN_ID, start record (first), agents (every robot, in one or more processes), "
    "then world (last), all with --wait-for-recorder and the same --config, --condition, --trial and --set; swarm "
    "does this for one trial. Give them the same EPHEM_TRIAL_KEY in the environment (64 hex digits, e.g. "
    "python3 -c 'import secrets; print(secrets.token_hex(32))'; without it the trial runs unauthenticated). "
    "After --ros-args: -p KEY:=VALUE and --params-file FILE set parameters as --set does (plus the standard node "
    "parameters such as use_sim_time), -r FROM:=TO remaps (-r __ns:=/swarm_a), --log-level LEVEL; ephem's own "
    "options go before --ros-args. docs/ros_cli.md has the details."
)


# The package whose share folder holds the installed experiment files (setup.py installs config/ there).
CONFIG_PACKAGE = "ephem_bringup"


def find_config(text: str) -> str:
    """An experiment file as given, or else by NAME in the installed configs: ``demo`` or ``demo.yaml``.

    A path that exists is taken as it is (relative to the current folder);
    a bare name that does not is looked up in ``share/ephem_bringup/config``
    of the ROS install (ament's index), as ``ros2 launch`` finds launch files.
    Not found anywhere: the text as given, whose reader then names it.
    """
    path = Path(os.path.expanduser(text))
    if path.exists() or os.sep in text:
        return text
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        return text
    try:
        share = Path(get_package_share_directory(CONFIG_PACKAGE)) / "config"
    except (PackageNotFoundError, ValueError, LookupError):
        return text
    for name in (text, f"{text}.yaml"):
        if (share / name).is_file():
            return str(share / name)
    return text


def add_trial_arguments(parser: argparse.ArgumentParser) -> None:
    """The options that name a trial (config, condition, trial, iterations, --set), and the ROS habits in --help."""
    parser.epilog = f"{parser.epilog} {TRIAL_HELP}" if parser.epilog else TRIAL_HELP
    parser.add_argument("--config", required=True, type=find_config,
                        help="experiment YAML file, e.g. config/demo.yaml, or the NAME of an installed one (demo, "
                        "study, modes: share/ephem_bringup/config)")
    parser.add_argument("--condition", help="condition name in the file (default: its first)")
    parser.add_argument("--trial", type=int, default=0, help="0-based trial index; seed = base_seed + trial (default 0)")
    parser.add_argument("--iterations", type=int, help="override the trial's iterations (default: the config's)")
    add_set_argument(parser)


def add_set_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                        help="override a parameter, e.g. --set brain.comm_range=2; repeatable; "
                             "conditions.NAME.KEY=VALUE for one condition; docs/parameters.md lists the keys "
                             "(default: none, the file's values)")


def trial_arguments(config: str | Path, condition: str, trial: int, iterations: int | None,
                    overrides: Sequence[str]) -> list[str]:
    """The options of :func:`add_trial_arguments` that name this trial, for another process's command line."""
    return ["--config", str(config), "--condition", condition, "--trial", str(trial),
            *(["--iterations", str(iterations)] if iterations is not None else []),
            *(arg for text in overrides for arg in ("--set", text))]


def load_trial(args: argparse.Namespace) -> TrialSpec:
    """The trial spec that :func:`add_trial_arguments`' options name; ConfigError if any is bad."""
    from ephem_core.config import load_experiment

    experiment = load_experiment(args.config, args.overrides)
    if args.iterations is not None and args.iterations <= 0:
        raise ConfigError(f"--iterations: must be an integer > 0, got {args.iterations}")
    return experiment.spec(args.condition, args.trial, args.iterations)


def positive_seconds(value: float | None, option: str) -> float | None:
    """A timeout argument: a finite number of seconds > 0 (NaN passes "> 0" checks and waits forever)."""
    if value is not None and not (math.isfinite(value) and value > 0):
        raise ConfigError(f"{option}: must be a finite number of seconds > 0, got {value}")
    return value


def output_path(text: str, option: str = "--out") -> Path:
    """An output path the system can hold: no name longer than the file system allows."""
    path = Path(text)
    for part in path.parts:
        if len(os.fsencode(part)) > NAME_MAX:
            raise ConfigError(f"{option} {text[:60]}...: a name of {len(part)} characters is longer than the "
                              f"file system allows ({NAME_MAX} bytes)")
    try:
        path.exists()
    except OSError as error:
        raise ConfigError(f"{option} {text}: unusable ({error.strerror or error})") from None
    return path


# How observations and commands travel between the world and the robots
# (docs/lockstep.md): one message per agents process and step each way
# ("batch"), or one per robot ("per-robot", the original per-robot topics).
TRANSPORTS = ("batch", "per-robot")


def add_transport_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--transport", choices=TRANSPORTS, default=TRANSPORTS[0],
                        help="observations and commands: one message per agents process and step (batch, "
                             "the default) or one per robot on /robot_<i>/observation and /command (per-robot); "
                             "every process of a trial must use the same")


# rcl's own arguments after --ros-args (ros2/rcl arguments.c): a value follows each in VALUED,
# the FLAGS stand alone. Anything else there is refused naming it (rclpy would raise
# UnknownROSArgsError with a traceback).
ROS_VALUED = ("-r", "--remap", "-e", "--enclave", "--log-level", "--log-config-file", "--log-file-name")
ROS_FLAGS = ("--enable-rosout-logs", "--disable-rosout-logs", "--enable-stdout-logs", "--disable-stdout-logs",
             "--enable-external-lib-logs", "--disable-external-lib-logs")
# Parameters every ROS node takes, given to rclpy as they are (not ephem settings).
NODE_PARAMETERS = ("use_sim_time", "start_type_description_service", "start_parameter_event_publisher")
NODE_PARAMETER_PREFIXES = ("qos_overrides.",)


def is_node_parameter(key: str) -> bool:
    """A standard ROS node parameter (``use_sim_time``, ``qos_overrides./topic...``), not an ephem setting."""
    return key in NODE_PARAMETERS or key.startswith(NODE_PARAMETER_PREFIXES)


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """Our own arguments, and the ``--ros-args ...`` tail that rclpy parses.

    ROS parameters in the tail (``-p KEY:=VALUE``, ``--param KEY:=VALUE``,
    ``--params-file FILE``) with ephem's keys mean what ``--set KEY=VALUE``
    means: they are checked here (an error names the ``-p`` or the file) and
    join our own arguments as ``--set`` options, so an unknown key is refused,
    never silently ignored. The standard node parameters (``use_sim_time``,
    ``qos_overrides.*``), remappings, log options and enclaves go to rclpy;
    ``--`` ends the tail; any other option there is a ConfigError naming it.
    """
    if "--ros-args" not in argv:
        return argv, []
    i = argv.index("--ros-args")
    own, tail = list(argv[:i]), argv[i + 1:]
    ros: list[str] = ["--ros-args"]
    j = 0
    while j < len(tail):
        arg = tail[j]
        if arg == "--ros-args":
            j += 1
            continue
        if arg == "--":  # the end of the ROS arguments: what follows is ours again
            own += tail[j + 1:]
            break
        if arg in ("-p", "--param", "--params-file", *ROS_VALUED) and j + 1 >= len(tail):
            raise ConfigError(f"--ros-args {arg}: needs a value")
        if arg in ("-p", "--param"):
            key, text = _param_override(arg, tail[j + 1])
            if is_node_parameter(key):
                ros += [arg, tail[j + 1]]
            else:
                own += ["--set", text]
        elif arg == "--params-file":
            texts, node_file = _params_file_overrides(tail[j + 1])
            own += [option for text in texts for option in ("--set", text)]
            ros += ["--params-file", node_file] if node_file else []
        elif arg in ROS_VALUED:
            ros += [arg, tail[j + 1]]
        elif arg in ROS_FLAGS:
            ros.append(arg)
            j += 1
            continue
        else:
            raise ConfigError(f"--ros-args: {arg!r} is not a ROS argument (after --ros-args come -p KEY:=VALUE, "
                              "--params-file FILE, -r FROM:=TO, --log-level LEVEL, ...; put ephem's own options "
                              "before --ros-args, or end the ROS arguments with --)")
        j += 2
    return own, ros if len(ros) > 1 else []


def remapped_namespace(ros_args: list[str], node_name: str) -> str:
    """The namespace ``-r [NODE:]__ns:=NS`` gives the node ``node_name`` ("/" without one), as rcl reads it
    (the first rule that applies), for what must be known before the node exists (a topic's resolved name)."""
    for flag, rule in zip(ros_args, ros_args[1:], strict=False):
        if flag not in ("-r", "--remap"):
            continue
        target, sep, value = rule.partition(":=")
        node, _, name = target.rpartition(":")
        if sep and name == "__ns" and node in ("", node_name):
            return "/" + value.strip("/")
    return "/"


def _param_override(option: str, text: str) -> tuple[str, str]:
    """(key, ``--set`` text) of ``-p KEY:=VALUE``, the key checked like ``--set``'s but named as ``-p``."""
    key, sep, value = text.partition(":=")
    if not sep or not key:
        raise ConfigError(f"--ros-args {option} {text}: expected KEY:=VALUE, e.g. -p brain.comm_range:=2.0")
    if not is_node_parameter(key):
        _check_parameter(f"{key}={value}", f"--ros-args {option} {text}")
    return key, f"{key}={value}"


def _check_parameter(text: str, where: str) -> None:
    """A ROS parameter with an ephem key, checked as ``--set`` would, its error worded for ``where``."""
    from ephem_core.config.overrides import parse_override

    try:
        parse_override(text)
    except ConfigError as error:
        message = str(error)
        head = f"--set {text}: "
        raise ConfigError(f"{where}: {message.removeprefix(head)}") from None


def _params_file_overrides(path: str) -> tuple[list[str], str | None]:
    """A ROS parameters file: the ``--set`` texts of its ephem keys, and a file of its node parameters for rclpy.

    Every ``ros__parameters`` section counts (any node name); nested keys are
    dotted, as ROS itself reads them. Standard node parameters
    (``use_sim_time``, ...) are written to a file of their own for rclpy
    (None: there are none).
    """
    import json
    import tempfile

    from ephem_core.config.loading import read_config_file

    try:  # read like a config file: a FIFO, a device or a YAML bomb is one clear error, not a hang
        document = read_config_file(Path(path))
    except ConfigError as error:
        raise ConfigError(f"--params-file {error}") from None
    if not isinstance(document, dict) or not all(isinstance(v, dict) and "ros__parameters" in v
                                                  for v in document.values()):
        raise ConfigError(f"--params-file {path}: expected NODE: {{ros__parameters: {{KEY: VALUE, ...}}}}")
    texts: list[str] = []
    node: dict[str, object] = {}

    def flatten(prefix: str, values: object) -> None:
        if isinstance(values, dict) and not is_node_parameter(prefix):
            for key, value in values.items():
                flatten(f"{prefix}.{key}" if prefix else str(key), value)
        elif is_node_parameter(prefix):
            node[prefix] = values
        else:
            text = f"{prefix}={json.dumps(values)}"
            _check_parameter(text, f"--params-file {path}: {prefix}")
            texts.append(text)

    for section in document.values():
        flatten("", section["ros__parameters"])
    if not node:
        return texts, None
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", prefix="ephem-node-params-", delete=False) as handle:
        json.dump({"/**": {"ros__parameters": node}}, handle)  # JSON is YAML
    return texts, handle.name


def program_name(prog: str | None = None) -> str:
    """The entry point's name, which starts its error lines: ``world``, ``sweep``, ..."""
    if prog:
        return prog
    name = Path(sys.argv[0]).stem.removesuffix("_main") if sys.argv and sys.argv[0] else ""  # python -m x.world_main
    return name if name and name not in ("__main__", "-c") else "ephem"


def run_main(main: Callable[[list[str]], int], argv: list[str] | None = None, prog: str | None = None) -> None:
    """Run a CLI main; an ephem user error prints one ``PROG: ...`` line and exits 2, no traceback."""
    try:
        code = main(sys.argv[1:] if argv is None else argv)
    except EphemError as error:
        print(f"{program_name(prog)}: {error}", file=sys.stderr)
        code = 2
    except KeyboardInterrupt:
        code = 130
    sys.exit(code)
