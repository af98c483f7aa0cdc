"""``record``: record one trial's topics to a rosbag2 bag (mcap by default).

    record --config config/demo.yaml --condition demo --trial 0 --out runs/demo/bag

The bag is finalised on SIGINT and SIGTERM; it is flushed every
``--flush-every`` iterations, so a SIGKILL loses at most that much. It stops
by itself when the world announces the end of the trial (after taking what
is still on the wire). The bag's metadata says whether the trial is clean
(``ephem.integrity``: complete, perturbed, why). Exit status: 0 for a
finished trial with every step recorded, 3 when steps are missing (also
when the trial ended before the recorder joined), 1 when no world appeared
within ``--world-timeout`` or the world left without announcing the end
(the bag is sealed, its verdict says so), 128 +
the signal's number when a signal stopped it before the end of the trial,
ended by SIGALRM (``cli.TEARDOWN_HUNG``; a shell says 142) when its node
could not be taken down within ``TEARDOWN_MAX`` seconds (Fast DDS can hang
there: ``ephem_core.ros.spin``); the bag is sealed, and the verdict
printed, before the node is taken down.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import TYPE_CHECKING

from ephem_core.cli import (EXIT_NOT_CLEAN, add_trial_arguments, add_world_timeout_argument, load_trial, output_path,
                            positive_seconds, remapped_namespace, run_main, split_ros_args, start_wait,
                            trial_key_from_env)
from ephem_core.errors import ConfigError
from ephem_core.integrity import Verdict

if TYPE_CHECKING:
    from ephem_analysis.record_node import RecordNode

TEARDOWN_MAX = 30.0  # s: one node's teardown takes well under a second; more is the Fast DDS hang


def parse_arguments(own: list[str]) -> argparse.Namespace:
    """``record``'s own arguments (the ROS ones split off), checked before anything is created."""
    parser = argparse.ArgumentParser(prog="record", description=(__doc__ or "").split("\n\n")[0].replace("``", ""))
    add_trial_arguments(parser)
    parser.add_argument("--out", required=True, metavar="BAG", help="bag folder to create (must not exist)")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="bag storage (default mcap)")
    parser.add_argument("--flush-every", type=int, default=1000, metavar="N",
                        help="iterations between flushes; a killed recorder loses at most this many (default 1000)")
    add_world_timeout_argument(parser)
    args = parser.parse_args(own)
    positive_seconds(args.world_timeout, "--world-timeout")
    if args.flush_every <= 0:  # 0 or less would never flush: a SIGKILL would lose everything
        raise ConfigError(f"--flush-every: must be an integer > 0, got {args.flush_every}")
    output_path(args.out)
    return args


def main(argv: list[str]) -> int:
    own, ros_args = split_ros_args(argv)
    args = parse_arguments(own)
    spec = load_trial(args)
    key = trial_key_from_env("record", "recording")  # None: unauthenticated, and the bag says so

    from ephem_core.ros import spin as ros_spin
    from ephem_analysis.bags import BagWriter
    from ephem_analysis.bags.reader import marked_if_other_config
    from ephem_analysis.record_node import RecordNode, knowledge_reader_bounds
    from ephem_core.ros.graph import RECORDER

    writer = BagWriter(args.out, spec.to_dict(), storage=args.storage, flush_every_steps=args.flush_every)
    node: RecordNode | None = None
    sealed: list[tuple[Verdict, int]] = []  # what finish() concluded, and the signal that stopped the recorder

    def finish(signalled: int) -> None:
        """Seal the bag with its verdict and say it, before the node is destroyed (that can hang)."""
        if node is not None:
            verdict = marked_if_other_config(conclude(node, signalled), node.end.world_config, spec.to_dict())
            writer.set_closing_data("ephem.integrity", json.dumps(verdict.to_dict(), sort_keys=True))
            if node.end.world_config is not None:  # the world's configuration, as it announced it
                writer.set_closing_data("ephem.world_config", node.end.world_config)
            sealed.append((verdict, signalled))
        writer.close()
        if node is not None and node.failed is None:
            print(f"recorded {node.messages} messages to {args.out}; trial {verdict.status} "
                  f"({verdict.authentication})" + (": " + "; ".join(verdict.reasons) if verdict.reasons else ""),
                  file=sys.stderr, flush=True)

    try:
        bounded = knowledge_reader_bounds(remapped_namespace(ros_args, RECORDER), len(spec.kinds))
        ros_spin.init("record", ros_args, bounded)
        node = RecordNode(writer, spec.robot_names, spec.world.dt, spec.iterations, spec.world.state_period, key,
                          start_wait(len(spec.kinds), args.world_timeout), spec.to_dict(), bounded)
        # On the end of the trial or SIGINT/SIGTERM, take what is still on the wire before closing the bag.
        # No drain for a recorder that refused the world's configuration: nothing of that trial is its to keep.
        ros_spin.spin([node], done=node.finished, activity=node.activity,
                      drain_if=lambda: node.failed is None and node.end.config_differs is None,
                      settled=node.holds_everything, before_teardown=finish, teardown_max=TEARDOWN_MAX,
                      on_spinning=lambda: print("recorder ready", file=sys.stderr, flush=True))
    finally:
        if not sealed:  # start-up failed: no spin, or it raised before finish()
            finish(0)
    if node.failed is not None:
        raise node.failed
    verdict, signalled = sealed[0]
    return exit_status(node, verdict, signalled)


def conclude(node: RecordNode, signalled: int) -> Verdict:
    """The trial's verdict from what the recorder saw, and how it ended (``signalled``: 0, or the signal)."""
    node.audit.take_end(node.end.ended)  # with each robot's final state, as the world counted them
    if node.end.ended is not None:  # stopped early by its stop condition: complete at that step
        node.audit.iterations = node.end.ended["finished"]
    node.audit.interrupted = interruption(node, signalled)
    return node.audit.verdict(end_required=True)


def interruption(node: RecordNode, signalled: int) -> str:
    """Why the recording stopped before the end of the trial ("" if it did not)."""
    if node.end.ended is not None:
        return ""
    if signalled:
        return f"the recorder was stopped by signal {signalled} before the end"
    return node.end.failure or ""


def exit_status(node: RecordNode, verdict: Verdict, signalled: int) -> int:
    """The recorder's exit status (the module doc), with the line that says why when it gave up."""
    from ephem_core.ros.graph import where

    if node.end.ended is None:
        if signalled:
            return 128 + signalled
        if node.end.failure is not None:
            print(f"record: {node.end.failure}", file=sys.stderr, flush=True)
            return 1
        return EXIT_NOT_CLEAN
    if node.last_step < 0:  # the latched end reached a recorder that never saw a step
        print(f"record: the trial on {where(node)} ended before this recorder joined", file=sys.stderr, flush=True)
    return 0 if verdict.complete else EXIT_NOT_CLEAN


def entry_point() -> None:
    run_main(main)


if __name__ == "__main__":
    entry_point()
