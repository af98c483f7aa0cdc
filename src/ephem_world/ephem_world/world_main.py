"""``world``: the world node of one trial.

    world --config config/demo.yaml --condition demo --trial 0

Runs the trial in lockstep with the robots and exits when it is done
(0), or when the robots never connected (1).
"""

from __future__ import annotations

import argparse
import sys

from ephem_core.cli import (COMMAND_TIMEOUT, START_WAIT_BASE, START_WAIT_PER_ROBOT, add_transport_argument,
                            add_trial_arguments, load_trial, positive_seconds, run_main, split_ros_args, start_wait)
from ephem_core.errors import ConfigError
from ephem_core import trial_key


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
    parser.add_argument("--wait-for-recorder", action="store_true",
                        help="do not start until the recorder says it has matched every writer of the trial (recorder/ready) "
                        "(default: start at once)")
    parser.add_argument("--recorders", type=int, default=1,
                        help="with --wait-for-recorder: how many recorder nodes to wait for (default 1)")
    add_transport_argument(parser)
    args = parser.parse_args(own)
    for name in ("command_timeout", "start_timeout"):
        positive_seconds(getattr(args, name), f"--{name.replace('_', '-')}")
    if args.recorders < 1:
        raise ConfigError(f"--recorders: must be >= 1, got {args.recorders}")
    spec = load_trial(args)
    key = trial_key.key_from_env()  # None: unauthenticated (docs/robustness.md, "Authentication")
    if key is None:
        print(f"world: no {trial_key.KEY_ENV}: running unauthenticated", file=sys.stderr, flush=True)

    from ephem_core.ros import spin as ros_spin
    from ephem_world.world_node import WorldNode

    ros_spin.init("world", ros_args)
    start_timeout = args.start_timeout if args.start_timeout is not None else start_wait(len(spec.kinds))
    node = WorldNode(spec, args.command_timeout, start_timeout, args.wait_for_recorder, recorders=args.recorders,
                     transport=args.transport, key=key)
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
