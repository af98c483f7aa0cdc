"""Shared command-line plumbing: trial arguments and clean failures for user errors."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from ephem_core.errors import ConfigError, EphemError

if TYPE_CHECKING:
    from ephem_core.config.trial import TrialSpec

# Lockstep timeouts, in wall-clock seconds. Either one firing makes a run
# depart from the deterministic protocol (a robot treated as idle, or a step
# ticked without all its messages), so they are for dead robots and links,
# not for a slow machine: generous by default, logged when they fire.
COMMAND_TIMEOUT = 10.0  # world: wait this long for a robot's command
BARRIER_TIMEOUT = 10.0  # robot: wait this long for a step's knowledge messages


def add_trial_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", required=True, help="experiment YAML file, e.g. config/demo.yaml")
    parser.add_argument("--condition", help="condition name in the file (default: its first)")
    parser.add_argument("--trial", type=int, default=0, help="0-based trial index; seed = base_seed + trial (default 0)")
    parser.add_argument("--iterations", type=int, help="override the trial's iterations (default: the config's)")
    add_set_argument(parser)


def add_set_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                        help="override a parameter, e.g. --set brain.comm_range=2; repeatable; "
                             "conditions.NAME.KEY=VALUE for one condition; docs/parameters.md lists the keys "
                             "(default: none, the file's values)")


def set_arguments(overrides: list[str]) -> list[str]:
    """``--set`` options that pass ``overrides`` on to a child process."""
    return [arg for text in overrides for arg in ("--set", text)]


def load_trial(args: argparse.Namespace, ros_args: Sequence[str] = ()) -> TrialSpec:
    """The trial spec that :func:`add_trial_arguments`' options name; ConfigError if any is bad.

    ``ros_args``' ``-p KEY:=VALUE`` and ``--params-file`` mean ``--set`` too
    (:mod:`ephem_core.config.ros_params`); ``--set`` comes last and wins.
    """
    from ephem_core.config import load_experiment
    from ephem_core.config.ros_params import ros_parameter_overrides

    experiment = load_experiment(args.config, [*ros_parameter_overrides(ros_args), *args.overrides])
    if args.iterations is not None and args.iterations <= 0:
        raise ConfigError(f"--iterations: must be an integer > 0, got {args.iterations}")
    return experiment.spec(args.condition, args.trial, args.iterations)


# How observations and commands travel between the world and the robots
# (docs/lockstep.md): one message per agents process and step each way
# ("batch"), or one per robot ("per-robot", the original per-robot topics).
TRANSPORTS = ("batch", "per-robot")


def add_transport_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--transport", choices=TRANSPORTS, default=TRANSPORTS[0],
                        help="observations and commands: one message per agents process and step (batch, "
                             "the default) or one per robot on /robot_<i>/observation and /command (per-robot); "
                             "every process of a trial must use the same")


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """Our own arguments, and the ``--ros-args ...`` tail that rclpy parses."""
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        return argv[:i], argv[i:]
    return argv, []


def run_main(main: Callable[[list[str]], int], argv: list[str] | None = None) -> None:
    """Run a CLI main; an ephem user error prints one line and exits 2, no traceback."""
    try:
        code = main(sys.argv[1:] if argv is None else argv)
    except EphemError as error:
        print(f"error: {error}", file=sys.stderr)
        code = 2
    except KeyboardInterrupt:
        code = 130
    sys.exit(code)
