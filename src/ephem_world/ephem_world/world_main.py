"""``world``: the world node of one trial.

    world --config config/demo.yaml --condition demo --trial 0

Runs the trial in lockstep with the robots and exits when it is done
(0), or when the robots never connected (1); ended by SIGALRM
(``cli.TEARDOWN_HUNG``; a shell says 142) when, the trial done, its node's
teardown hangs past ``TEARDOWN_MAX`` s (``ephem_core.ros.spin``).
"""

from __future__ import annotations

import argparse
import sys

from ephem_core.cli import (COMMAND_TIMEOUT, START_WAIT_BASE, START_WAIT_PER_ROBOT, add_recorder_arguments,
                            add_transport_argument, add_trial_arguments, load_trial, positive_seconds, run_main,
                            split_ros_args, start_wait, trial_key_from_env)
from ephem_core.errors import ConfigError


TEARDOWN_MAX = 30.0  # s: the world's one node goes down in well under a second


def main(argv: list[str]) -> int:
    own, ros_args = split_ros_args(argv)
    parser = argparse.ArgumentParser(prog="world", description=__doc__.split("\n\n")[0].replace("``", ""))
    add_trial_arguments(parser)
    parser.add_argument("--command-timeout", type=float, default=COMMAND_TIMEOUT,
                        help=f"seconds to wait for a robot's command before treating it as idle (default {COMMAND_TIMEOUT:g})")
    parser.add_argument("--start-timeout", type=float, default=None,
                        help=f"seconds to wait for every robot to connect (default: {START_WAIT_BASE:g} + "
                             f"{START_WAIT_PER_ROBOT:g} per robot; "
                             "DDS discovery grows with the number of nodes)")
    add_recorder_arguments(parser, "the recorder says it has matched every writer of the trial (recorder/ready)")
    add_transport_argument(parser)
    args = parser.parse_args(own)
    for name in ("command_timeout", "start_timeout"):
        positive_seconds(getattr(args, name), f"--{name.replace('_', '-')}")
    if args.recorders < 1:
        raise ConfigError(f"--recorders: must be >= 1, got {args.recorders}")
    spec = load_trial(args)
    key = trial_key_from_env("world")

    from ephem_core.ros import spin as ros_spin
    from ephem_world.world_node import WorldNode

    ros_spin.init("world", ros_args)
    node = WorldNode(spec, args.command_timeout, start_wait(len(spec.kinds), args.start_timeout),
                     args.wait_for_recorder, recorders=args.recorders, transport=args.transport, key=key)
    # A teardown hung in Fast DDS (ephem_core.ros.spin) ends the world with status 1, not never.
    ros_spin.spin([node], done=lambda: node.done, teardown_max=TEARDOWN_MAX)
    if node.failed:
        print(f"world: {node.failed}", file=sys.stderr, flush=True)
        return 1
    return 0 if node.done else 130


def entry_point() -> None:
    run_main(main)


if __name__ == "__main__":
    entry_point()
