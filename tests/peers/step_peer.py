"""A well-behaved lockstep peer (``world --lockstep-peer watcher``): it acknowledges every step it hears.

    step_peer.py --dt 0.01 --iterations N [--stop-at K] [--name watcher]

With ``--stop-at K`` it stops acknowledging at step K (a monitor that hangs):
the world then declares it missing and the trial is perturbed. On SIGINT it
prints ``RESULT {"steps": [first, last], "heard": n, "acked": last}``.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys

import rclpy
from rclpy.experimental import EventsExecutor

from ephem_core.ros.lockstep_peer import LockstepPeer


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dt", type=float, required=True)
    parser.add_argument("--iterations", type=int, required=True)
    parser.add_argument("--stop-at", type=int, default=None)
    parser.add_argument("--name", default="watcher")
    args = parser.parse_args()
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    node = rclpy.create_node(args.name)
    heard: list[int] = []

    def on_step(step: int) -> None:
        heard.append(step)
        if args.stop_at is None or step < args.stop_at:
            peer.ack(step)

    peer = LockstepPeer(node, args.dt, on_step, iterations=args.iterations)
    executor = EventsExecutor()
    executor.add_node(node)
    while not stop["now"]:
        executor.spin_once(timeout_sec=0.1)
    print("RESULT " + json.dumps({"steps": [heard[0], heard[-1]] if heard else [], "heard": len(heard),
                                  "acked": peer.acked}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
