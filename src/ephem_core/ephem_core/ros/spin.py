"""How every ephem process runs its nodes: one EventsExecutor, a clean stop on SIGINT/SIGTERM.

rclpy's own signal handling would shut the context down inside the signal
handler, possibly in the middle of a callback (a recorder's write). Here a
signal only sets a flag; the loop sees it between callbacks, and the nodes
are destroyed and the context shut down in order, after which the caller
finalises what it owns (the recorder's bag).
"""

from __future__ import annotations

import faulthandler
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from types import FrameType

import rclpy
from rclpy.duration import Duration
from rclpy.executors import Executor
from rclpy.experimental.events_executor import EventsExecutor
from rclpy.node import Node
from rclpy.task import Future
from rclpy.utilities import ok, try_shutdown

from ephem_core.cli import DRAIN_IDLE, DRAIN_MAX, SIGNAL_DRAIN

from ephem_core.ros import fastdds_profile, timeline  # noqa: F401  (timeline: with EPHEM_TIMELINE, every process samples its CPU)

# Seconds of events the executor runs in C++ between two looks at ``done()`` and the stop flag. One
# spin_once per event cost a Python round (the call, ``ok()``, ``done()``) for every message: at
# N = 50 about 70 deliveries per step in an agents process. The end of a trial or a signal is seen
# at most this much later.
SPIN_SLICE = 0.02


# rclpy's sim time (use_sim_time) subscribes to the absolute /clock. This rule
# makes it the node's own namespace's clock, where the world publishes the
# relative `clock` (ephem_core.topics): a no-op in the root namespace, and under
# `-r __ns:=/swarm_a` two swarms on one domain keep apart clocks. A /clock rule
# of the caller's own comes first, and rcl applies the first rule that matches.
CLOCK_FOLLOWS_NAMESPACE = ("--ros-args", "-r", "/clock:=clock")


# The signal that asked this process to stop (0: none yet), and the handlers it replaced.
_stop = {"signal": 0}
_previous: dict[int, object] = {}


def _request_stop(signum: int, frame: FrameType | None) -> None:
    _stop["signal"] = signum


def _catch_stop_signals() -> None:
    """SIGINT and SIGTERM only set ``_stop`` from here on (idempotent).

    Caught from ``init`` on, not from ``spin``: a node is on the graph as soon
    as it is made, and a signal sent once it is seen there (before its
    process spins) must stop it like any other, not kill it mid-construction.
    """
    for sig in (signal.SIGINT, signal.SIGTERM):
        if sig not in _previous:
            _previous[sig] = signal.signal(sig, _request_stop)


def _release_stop_signals() -> None:
    for sig, handler in _previous.items():
        signal.signal(sig, handler)  # type: ignore[arg-type]  # what signal.signal gave back
    _previous.clear()
    _stop["signal"] = 0


def init(program: str, ros_args: Sequence[str], bounded_readers: Mapping[str, int] | None = None,
         ignore_local_endpoints: bool = False) -> bool:
    """``rclpy.init`` with ``--ros-args ...`` passed on and rclpy's signal handlers off.

    From here on SIGINT and SIGTERM set the stop flag that ``spin`` obeys.
    Also points Fast DDS at ephem's memory profile (``fastdds_profile``, with
    ``bounded_readers``: resolved topic -> samples this process's readers of
    it hold at most, and ``ignore_local_endpoints``), before any participant
    exists. Returns whether local endpoints are ignored: asked for, and not
    overruled by a profile file of the user's own.
    """
    _catch_stop_signals()
    path = fastdds_profile.apply(bounded_readers=bounded_readers, ignore_local_endpoints=ignore_local_endpoints)
    rclpy.init(args=[program, *ros_args, *CLOCK_FOLLOWS_NAMESPACE],
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    return ignore_local_endpoints and path is not None


def spin(nodes: Sequence[Node], done: Callable[[], bool] = lambda: False,
         activity: Callable[[], int] | None = None, drain_if: Callable[[], bool] = lambda: True,
         settled: Callable[[], bool] = lambda: True,
         before_teardown: Callable[[int], None] | None = None, teardown_max: float | None = None,
         on_spinning: Callable[[], None] = lambda: None) -> int:
    """Spin ``nodes`` until ``done()`` or SIGINT/SIGTERM; returns the signal's number (0: none).

    With ``activity`` (a count that grows with every message handled), the
    loop does not stop at once (unless ``drain_if()`` is false, e.g. after a
    write error): spinning goes on until nothing new has arrived for
    ``DRAIN_IDLE`` seconds (at most ``DRAIN_MAX``), so a recorder stopped
    right after the trial still takes the messages already on the wire.
    Until ``settled()`` a quiet wire does not end the drain either (at most
    ``DRAIN_MAX``): a sample lost on a reliable stream is repaired only at
    the writer's next heartbeat (seconds), and holds back every later sample
    of its writer meanwhile. ``settled()`` says when nothing more is owed
    (a recorder: every step and final state it expects is in, or the writer
    that owes it has left the graph), not a guess at how long a repair takes.
    Destroys the nodes and shuts rclpy down before returning; first it calls
    ``before_teardown(signal number)``, where what must not be lost (a bag)
    is finished: destroying a node can hang in Fast DDS (:func:`_teardown`).
    ``teardown_max``: seconds the teardown may take before every thread's
    stack goes to stderr and SIGALRM ends the process (``cli.TEARDOWN_HUNG``;
    the main thread only).
    ``on_spinning()`` runs once SIGINT and SIGTERM are this loop's (the line that says a process is up):
    a signal sent as soon as that line is read stops the loop like any other.
    """
    stop = _stop
    _catch_stop_signals()
    on_spinning()
    executor = EventsExecutor()
    for node in nodes:
        executor.add_node(node)
    never = Future()  # spin_until_future_complete then runs events for SPIN_SLICE seconds
    try:
        while not stop["signal"] and not done() and ok():
            executor.spin_until_future_complete(never, timeout_sec=SPIN_SLICE)
        if activity is not None and drain_if():
            # After a signal mid-trial the wire never goes quiet: take what is on it for a moment, then stop.
            seconds = min(DRAIN_MAX, SIGNAL_DRAIN) if stop["signal"] and not done() else DRAIN_MAX
            # after a signal nothing more is owed: the drain ends once the wire is quiet
            _drain(executor, activity, seconds, settled=lambda: bool(stop["signal"]) or settled())
    finally:
        try:
            if before_teardown is not None:
                before_teardown(stop["signal"])
        finally:
            _teardown(executor, nodes, teardown_max)
        signum = stop["signal"]
        _release_stop_signals()
    return signum


def _drain(executor: Executor, activity: Callable[[], int], seconds: float, settled: Callable[[], bool]) -> None:
    """Run events until nothing new has arrived for DRAIN_IDLE seconds and ``settled()``, at most ``seconds``."""
    deadline = time.monotonic() + seconds
    seen, quiet_since = activity(), time.monotonic()
    while ok() and time.monotonic() < deadline and (time.monotonic() - quiet_since < DRAIN_IDLE or not settled()):
        executor.spin_once(timeout_sec=0.05)
        if activity() != seen:
            seen, quiet_since = activity(), time.monotonic()


def _teardown(executor: Executor, nodes: Sequence[Node], teardown_max: float | None) -> None:
    """Destroy the nodes and shut rclpy down; past ``teardown_max`` seconds, every thread's stack goes to
    stderr and, a second later, SIGALRM ends the process (``cli.TEARDOWN_HUNG``)."""
    # Seen once in ~20 trials (gdb): rcl_node_fini -> Fast DDS's destroy_participant waiting, at
    # full CPU and forever, in set_listener for a discovery callback that waits on a lock the
    # destroying thread holds, while the trial's other participants leave. Seen again in a world,
    # 1 of 8 20000-step trials: EventsExecutor.shutdown -> an event handler's __exit__. Python's signal
    # handlers never run again; faulthandler's watchdog is a C thread and still can, and SIGALRM's
    # default action is the kernel's. Its own status says "hung in teardown" to swarm, where
    # faulthandler's exit (1) would say "failed".
    watched = teardown_max if threading.current_thread() is threading.main_thread() else None  # signals: main only
    if watched is not None:
        faulthandler.dump_traceback_later(watched)
        previous = signal.signal(signal.SIGALRM, signal.SIG_DFL)
        signal.setitimer(signal.ITIMER_REAL, watched + 1.0)
    for node in nodes:
        executor.remove_node(node)
        node.destroy_node()
    executor.shutdown()
    try_shutdown()
    if watched is not None:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        faulthandler.cancel_dump_traceback_later()


def wait_all_acked(publishers: Sequence[object], seconds: float) -> bool:
    """Block until every reader acknowledged every publisher's messages, at most ``seconds`` in all;
    whether they all did.

    Reliable data a reader has not acknowledged dies with its writer: a process
    that exits at once after its last message would lose it to a lagging reader.
    One bound for the publishers together, not one each: past it, each remaining
    publisher is looked at without waiting, and every one not acknowledged is
    named on stderr (what its readers lack is lost with this process).
    """
    end = time.monotonic() + seconds
    unacknowledged = []
    for publisher in publishers:
        left = max(0.0, end - time.monotonic())
        if not publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):  # type: ignore[attr-defined]
            unacknowledged.append(str(getattr(publisher, "topic_name", publisher)))
    if unacknowledged:
        listed = ", ".join(unacknowledged[:5]) + (", ..." if len(unacknowledged) > 5 else "")
        print(f"{len(unacknowledged)} writer(s) not acknowledged by every reader at the end of the trial; what "
              f"their readers lack is lost with this process: {listed}", file=sys.stderr, flush=True)
    return not unacknowledged
