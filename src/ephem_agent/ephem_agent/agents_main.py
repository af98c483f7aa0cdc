"""``agents``: one process hosting one or many robot nodes.

    agents --config config/demo.yaml --condition demo --trial 0 --robots 0-9

All nodes share one ``rclpy.experimental.EventsExecutor`` (about 10x the
single-threaded executor's throughput here, BRIEF section 10). Exits 0 when
the world announces the end of the trial; 1 when no world appeared within
``--world-timeout`` or the world left without announcing the end; 128 + the
signal's number when a signal stops it before that (the trial lost its
robots: not a success); ended by SIGALRM (``cli.TEARDOWN_HUNG``; a shell
says 142) when, the trial over, taking its nodes down hangs past
``TEARDOWN_BASE`` + ``TEARDOWN_PER_NODE`` s per node (Fast DDS can hang
there: ``ephem_core.ros.spin``).
"""

from __future__ import annotations

import argparse
import os
import sys

from ephem_core.cli import (ACK_WAIT, BARRIER_TIMEOUT, add_recorder_arguments, add_transport_argument,
                            add_trial_arguments, add_world_timeout_argument, load_trial, positive_seconds, run_main,
                            split_ros_args, start_wait, trial_key_from_env)
from ephem_core.config.trial import TrialSpec
from ephem_core.errors import ConfigError
from ephem_core.seeding import robot_seeds

# Seconds an agents process may take to take its nodes down: each endpoint's removal is announced to every
# participant, seconds per hundred nodes on a busy machine (swarm allows the same before its kill).
TEARDOWN_BASE = 30.0
TEARDOWN_PER_NODE = 0.5


def parse_robots(text: str | None, n: int) -> list[int]:
    """'0-4,7' -> [0, 1, 2, 3, 4, 7]; None -> every robot."""
    if text is None:
        return list(range(n))
    indices: list[int] = []
    try:
        for part in text.split(","):
            if "-" in part:
                first, last = (int(v) for v in part.split("-", 1))
                for i in (first, last):  # before the range is built: '0-100000000000' is no list to make
                    if not 0 <= i < n:
                        raise ConfigError(f"--robots: robot {i} does not exist (the trial has robots 0..{n - 1})")
                if last < first:
                    raise ConfigError(f"--robots: the range {part!r} is empty (write the lower index first)")
                indices += range(first, last + 1)
            elif part:
                indices.append(int(part))
    except ValueError:
        raise ConfigError(f"--robots: expected indices like '0-4,7', got {text[:80]!r}") from None
    bad = [i for i in indices if not 0 <= i < n]
    if bad:
        raise ConfigError(f"--robots: robot {bad[0]} does not exist (the trial has robots 0..{n - 1})")
    if not indices:
        raise ConfigError("--robots: no robot selected")
    return sorted(set(indices))


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="agents", description=(__doc__ or "").split("\n\n")[0].replace("``", ""))
    add_trial_arguments(parser)
    parser.add_argument("--robots", help="robot indices to host, e.g. '0-24' (default: all)")
    parser.add_argument("--barrier-timeout", type=float, default=BARRIER_TIMEOUT,
                        help="seconds to wait for a step's knowledge messages before going on; below the world's "
                             f"--command-timeout, so that it fires first (default {BARRIER_TIMEOUT:g}, "
                             "swarm passes half its --command-timeout)")
    add_recorder_arguments(parser, "every robot's knowledge writers have matched the recorders' readers too")
    add_transport_argument(parser)
    add_world_timeout_argument(parser)
    return parser


def main(argv: list[str]) -> int:
    own, ros_args = split_ros_args(argv)
    args = _parser().parse_args(own)
    spec = load_trial(args)
    indices = parse_robots(args.robots, len(spec.kinds))
    positive_seconds(args.barrier_timeout, "--barrier-timeout")
    positive_seconds(args.world_timeout, "--world-timeout")
    if args.recorders < 1:
        raise ConfigError(f"--recorders: must be >= 1, got {args.recorders}")
    return host_robots(spec, args, indices, trial_key_from_env("agents"), ros_args)


def host_robots(spec: TrialSpec, args: argparse.Namespace, indices: list[int], key: bytes | None,
                ros_args: list[str]) -> int:
    """The ROS part of ``main``: spin the host and its robots' nodes until the trial ends; the exit status."""
    from ephem_core.ros import spin as ros_spin
    from ephem_core.ros.graph import TrialEndWatch
    from ephem_agent.agent_node import AgentNode
    from ephem_agent.robot_log import robot_end_line, robots_start_line
    from ephem_agent.host_node import AgentsHost

    seeds = robot_seeds(spec.seed, len(spec.kinds))
    # The host hears its own robots in-process: DDS would hand their messages back to this process.
    own_ear = ros_spin.init("agents", ros_args, ignore_local_endpoints=True)
    batch = args.transport == "batch"
    recorders = args.recorders if args.wait_for_recorder else 0
    host = AgentsHost(spec, indices, args.barrier_timeout, batch, key, recorders, own_ear)
    nodes = [AgentNode(spec, i, seeds[i], host, key, batch) for i in indices]
    host.attach(nodes)
    end = TrialEndWatch(host, spec.iterations, start_wait(len(spec.kinds), args.world_timeout), key,
                        spec.to_dict())  # one trial, one config
    host.start_gate = lambda: end.world_config is not None and end.failure is None

    def finished() -> bool:
        if end.failure is not None:
            return True
        if end.ended is None:
            return False
        # One bound for all robots of this process.
        ros_spin.wait_all_acked([p for node in nodes for p in node.recorded_publishers()], ACK_WAIT)
        return True

    def say_started() -> None:
        print(robots_start_line(spec, indices, os.environ.get("ROS_DOMAIN_ID")), file=sys.stderr, flush=True)

    def say_ended(_signalled: int) -> None:
        # Before the nodes are destroyed: a teardown that hangs in Fast DDS (ephem_core.ros.spin) loses no line.
        for node in nodes:
            print(robot_end_line(node.brain.name, node.brain.counts,
                                 None if end.ended is None else end.ended["finished"]), file=sys.stderr, flush=True)

    signalled = ros_spin.spin([host, *nodes], done=finished, on_spinning=say_started, before_teardown=say_ended,
                              teardown_max=TEARDOWN_BASE + TEARDOWN_PER_NODE * len(nodes))
    if end.ended is None and not signalled and end.failure is not None:
        print(f"agents: {end.failure}", file=sys.stderr, flush=True)
        return 1
    if end.ended is None:
        # Stopped before the world announced the end: the trial lost these robots.
        print(f"agents: stopped by signal {signalled} before the end of the trial", file=sys.stderr, flush=True)
        return 128 + signalled if signalled else 1
    return 0


def entry_point() -> None:
    run_main(main)


if __name__ == "__main__":
    entry_point()
