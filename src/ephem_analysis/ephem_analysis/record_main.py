"""``record``: record one trial's topics to a rosbag2 bag (mcap by default).

    record --config config/demo.yaml --condition demo --trial 0 --out runs/demo/bag

The bag is finalised on SIGINT and SIGTERM; it is flushed every
``--flush-every`` iterations, so a SIGKILL loses at most that much.
"""

from __future__ import annotations

import argparse
import sys

from ephem_core.cli import add_trial_arguments, load_trial, run_main, split_ros_args


def main(argv: list[str]) -> int:
    own, ros_args = split_ros_args(argv)
    parser = argparse.ArgumentParser(prog="record", description=__doc__.split("\n\n")[0].replace("``", ""))
    add_trial_arguments(parser)
    parser.add_argument("--out", required=True, metavar="BAG", help="bag folder to create (must not exist)")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="bag storage (default mcap)")
    parser.add_argument("--flush-every", type=int, default=1000, metavar="N",
                        help="iterations between flushes; a killed recorder loses at most this many (default 1000)")
    args = parser.parse_args(own)
    spec = load_trial(args)

    from ephem_core.ros import spin as ros_spin
    from ephem_analysis.bags import BagWriter
    from ephem_analysis.record_node import RecordNode

    writer = BagWriter(args.out, spec.to_dict(), storage=args.storage, flush_every_steps=args.flush_every)
    try:
        ros_spin.init("record", ros_args)
        node = RecordNode(writer, spec.robot_names, spec.world.dt)
        print("recorder ready", file=sys.stderr, flush=True)
        # On SIGINT/SIGTERM, take what is still on the wire before closing the bag.
        ros_spin.spin([node], done=lambda: node.failed is not None, activity=lambda: node.messages)
    finally:
        writer.close()
    if node.failed is not None:
        raise node.failed
    print(f"recorded {node.messages} messages to {args.out}", file=sys.stderr, flush=True)
    return 0


def entry_point() -> None:
    run_main(main)


if __name__ == "__main__":
    entry_point()
