"""``view``: watch a trial in the browser, live or from a bag (served on 127.0.0.1 only).

    view --config config/demo.yaml --condition demo --trial 0    # live, on this ROS_DOMAIN_ID
    view --bag runs/demo/demo_trial00                            # replay: play, pause, seek

Prints the page's address (``http://127.0.0.1:8780/`` by default) and serves
until Ctrl-C. The page draws the arena, the zones, the targets and the
robots (colour: colours known; thick rim: innate knowledge; white dot: a
learned subtree; ring: an open query), the Knowledge% and targets-collected
curves, the step and the speed. See docs/viewer.md.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shlex
import signal
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from ephem_core.cli import (add_trial_arguments, add_world_timeout_argument, load_trial, positive_seconds, run_main,
                            split_ros_args, start_wait, trial_arguments)
from ephem_core.errors import ConfigError

if TYPE_CHECKING:
    from ephem_core.config import TrialSpec

    from ephem_analysis.view_server import FrameStore, ViewServer


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="view", description=__doc__.split("\n\n")[0].replace("``", ""),
                                     epilog="Live mode takes the trial arguments of world/agents/record (the viewer "
                                     "needs the robot names and the arena); replay takes --bag only.")
    add_trial_arguments(parser)
    for action in parser._actions:  # --config is required for live mode only
        if action.dest == "config":
            action.required = False
            action.help = "experiment YAML file of the live trial, e.g. config/demo.yaml (live mode)"
    parser.add_argument("--bag", type=Path, help="replay this bag folder instead of watching a live run "
                        "(default: live)")
    parser.add_argument("--port", type=int, default=8780, help="TCP port on 127.0.0.1 (default 8780; 0: any free)")
    parser.add_argument("--open", action="store_true", help="also open the page in the default browser (default: no)")
    parser.add_argument("--verbose", action="store_true", help="log every HTTP request (default: errors only)")
    add_world_timeout_argument(parser)
    return parser


def _wait_for_signal() -> None:
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        while not stop.wait(0.5):
            pass
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@contextlib.contextmanager
def _serving(store: FrameStore, args: argparse.Namespace, what: str) -> Iterator[ViewServer]:
    """The page served on ``--port`` and announced for the ``with`` block, the server closed after it."""
    from ephem_analysis.view_server import ViewServer

    if not 0 <= args.port <= 65535:
        raise ConfigError(f"--port: must be in 0..65535, got {args.port}")
    try:
        server = ViewServer(store, args.port, args.verbose)
    except OSError as error:
        raise ConfigError(f"--port {args.port}: cannot listen on 127.0.0.1 ({error.strerror}); "
                          "choose another port, or --port 0 for any free one") from None
    server.start()
    try:
        print(f"view: {server.url}  ({what}; Ctrl-C to stop)", flush=True)
        if args.open:
            import webbrowser

            webbrowser.open(server.url)
        yield server
    finally:
        server.shutdown()
        server.server_close()


def replay(args: argparse.Namespace) -> int:
    from ephem_analysis.bags import BagError
    from ephem_analysis.view_model import load_bag
    from ephem_analysis.view_server import FrameStore

    print(f"view: reading {args.bag} ...", file=sys.stderr, flush=True)
    try:
        meta, frames, steps = load_bag(args.bag)
    except BagError as error:
        raise ConfigError(str(error)) from None
    if not frames:
        raise ConfigError(f"{args.bag}: the bag holds no /world/state message, nothing to show")
    store = FrameStore(meta)
    store.extend(frames)
    with _serving(store, args, f"replay of {meta['name']}: {len(frames)} frames, {steps} steps"):
        _wait_for_signal()
    return 0


def start_hint(args: argparse.Namespace, spec: TrialSpec, domain: str | None) -> str:
    """What to start for the trial this viewer waits for, and on which ROS domain (console and page)."""
    command = ["swarm", *trial_arguments(args.config, spec.condition, args.trial, args.iterations, args.overrides),
               "--out", "BAG"]
    where = f"ROS_DOMAIN_ID={domain}" if domain else "ROS_DOMAIN_ID unset (domain 0)"
    return (f"start the trial on the same domain ({where}): {shlex.join(command)}; or by hand, record, agents, "
            "then world with the same --config, --condition, --trial and EPHEM_TRIAL_KEY (world --help)")


def live(args: argparse.Namespace, ros_args: list[str]) -> int:
    from ephem_analysis.view_model import ViewModel, trial_meta
    from ephem_analysis.view_server import FrameStore

    spec = load_trial(args)
    meta = trial_meta(spec.to_dict(), "live")
    hint = start_hint(args, spec, os.environ.get("ROS_DOMAIN_ID"))
    meta["start_hint"] = hint
    from ephem_core.ros import spin as ros_spin
    from ephem_analysis.view_node import ViewNode

    node: ViewNode | None = None  # the page asks for the status before the node exists
    store = FrameStore(meta, lambda: node.status() if node is not None else {"state": "waiting"})
    with _serving(store, args, f"live: {spec.name}, {len(spec.kinds)} robots"):
        ros_spin.init("view", ros_args)
        node = ViewNode(spec.robot_names, ViewModel(spec.kinds, spec.brain.query_timeout), store, spec.iterations,
                        start_wait(len(spec.kinds), args.world_timeout))
        print(f"[view] waiting for the trial: {hint}", file=sys.stderr, flush=True)
        ros_spin.spin([node], done=node.gave_up)
    if node.gave_up():
        print(f"view: {node.end.failure}", file=sys.stderr, flush=True)
        return 1
    return 0


def main(argv: list[str]) -> int:
    own, ros_args = split_ros_args(argv)
    parser = build_parser()
    args = parser.parse_args(own)
    positive_seconds(args.world_timeout, "--world-timeout")
    if args.bag is not None:
        if args.config is not None:
            parser.error("--bag replays a bag; --config is for a live trial: give one of them")
        return replay(args)
    if args.config is None:
        parser.error("give --config (and --condition, --trial) to watch a live trial, or --bag PATH to replay one")
    return live(args, ros_args)


def entry_point() -> None:
    run_main(main, prog="view")


if __name__ == "__main__":
    entry_point()
