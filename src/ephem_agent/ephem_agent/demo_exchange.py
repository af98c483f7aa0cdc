"""A knowledge query and its answer, between two processes, over DDS.

``exchange_demo`` (``scripts/run exchange_demo``, or ``ros2 run ephem_agent
exchange_demo`` on a ROS install) starts a responder process, a robot of kind
M that knows every colour, and then asks it, as a robot of kind I, for the
subtree that handles one colour: a ``KnowledgeQuery`` on ``/knowledge/query``,
answered by a ``KnowledgeResponse`` on ``/knowledge/response`` that carries
the subtree as its canonical string. The asker parses the string with the
real codec and prints what was asked and answered. Topics and QoS are the
swarm's own (``ephem_core.topics``, ``ephem_core.ros.qos.KNOWLEDGE``).

The smallest check that two processes can speak the knowledge protocol over
DDS (tests/test_knowledge_exchange.py runs it). Exit status 0 when the answer
came back and parsed, 1 otherwise; every wait is bounded by ``--timeout``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from collections.abc import Callable
from types import TracebackType
from typing import TYPE_CHECKING, Any

from ephem_core.topics import QUERY as QUERY_TOPIC
from ephem_core.topics import RESPONSE as RESPONSE_TOPIC

if TYPE_CHECKING:  # imported when a role runs: --help and argument errors need no ROS
    from rclpy.node import Node
    from rclpy.publisher import Publisher
    from rclpy.subscription import Subscription

COLOUR_NAMES = ("RED", "GREEN", "YELLOW", "BLUE")  # KnowledgeQuery.RED..BLUE, for the printout


def _say(who: str, text: str) -> None:
    print(f"[{who}] {text}", flush=True)


class _DemoNode:
    """One role's rclpy context, node and executor; all three shut down when the ``with`` block ends."""

    def __init__(self, name: str):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        rclpy.init()
        self.node: Node = rclpy.create_node(name)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def spin_until(self, done: Callable[[], bool], deadline: float) -> bool:
        """Spin until ``done()`` (True) or the monotonic ``deadline`` passes (False)."""
        while not done():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.05)
        return True

    def __enter__(self) -> _DemoNode:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        from rclpy.utilities import try_shutdown

        self.executor.shutdown()
        self.node.destroy_node()
        try_shutdown()


def _example_subtree(colour: int) -> str:
    """The canonical string of an M robot's subtree for ``colour``."""
    from ephem_core.arena import ArenaGeometry
    from ephem_agent.codec import serialize
    from ephem_agent.subtree import colour_handler

    arena = ArenaGeometry(width=20.0, height=20.0, zone_size=2.0)
    zone_x, zone_y = arena.zone_centre(colour)
    return serialize(colour_handler(colour, zone_x, zone_y, radius=1.0, reach=0.25))


class _Responder:
    """A robot of kind M on ``node``: answers every query of ``asker``, until the asker has come and gone."""

    def __init__(self, node: Node, name: str, asker: str):
        from ephem_interfaces.msg import KnowledgeQuery, KnowledgeResponse

        from ephem_core.ros import qos

        self.name, self.asker = name, asker
        self.pending: list[Any] = []  # KnowledgeQuery messages not answered yet
        self.answered = 0
        self.seq = 0
        self.seen = False  # the asker's query writer was matched once
        self.publisher = node.create_publisher(KnowledgeResponse, RESPONSE_TOPIC, qos.KNOWLEDGE)
        self.subscription = node.create_subscription(KnowledgeQuery, QUERY_TOPIC, self.on_query, qos.KNOWLEDGE)

    def on_query(self, query: Any) -> None:
        if query.asker == self.asker:
            self.pending.append(query)

    def answer(self, query: Any) -> None:
        from ephem_interfaces.msg import KnowledgeResponse

        self.seq += 1
        subtree = _example_subtree(query.colour)
        if not self.answered:
            _say(self.name, f"heard query {query.query_id} from {query.asker} for {COLOUR_NAMES[query.colour]}; "
                            f"answering with {subtree}")
        self.publisher.publish(KnowledgeResponse(step=query.step, seq=self.seq, query_id=query.query_id,
                                                 responder=self.name, asker=query.asker, x=15.0, y=4.5,
                                                 colour=query.colour, subtree=subtree))
        self.answered += 1

    def done(self) -> bool:
        """Answer what is pending; True once the asker was seen and has gone again."""
        # Answer only once the asker's response reader is matched, so the
        # reliable writer has somebody to deliver to.
        while self.pending and self.publisher.get_subscription_count() > 0:
            self.answer(self.pending.pop(0))
        count = self.subscription.get_publisher_count()
        self.seen = self.seen or count > 0
        return self.answered > 0 and self.seen and count == 0


def run_responder(name: str, asker: str, timeout: float) -> int:
    """Answer every query of ``asker``; return once the asker has left."""
    with _DemoNode(name) as demo:
        deadline = time.monotonic() + timeout
        responder = _Responder(demo.node, name, asker)
        _say(name, f"robot of kind M, knows {' '.join(COLOUR_NAMES)}; listening on {QUERY_TOPIC}")
        ok = demo.spin_until(responder.done, deadline)
        if not responder.answered:
            _say(name, f"error: no query from {asker} within {timeout:.0f} s")
            return 1
        if not ok:
            _say(name, f"the asker did not leave within {timeout:.0f} s; stopping anyway")
        return 0


def run_asker(name: str, responder: str, colour: int, timeout: float) -> int:
    """Ask for ``colour`` until answered; parse and print the answer."""
    from ephem_interfaces.msg import KnowledgeQuery, KnowledgeResponse

    from ephem_core.ros import qos

    with _DemoNode(name) as demo:
        start = time.monotonic()
        deadline = start + timeout
        query_id = 1
        responses: list[Any] = []  # KnowledgeResponse messages to our query

        def on_response(response: Any) -> None:
            if response.asker == name and response.query_id == query_id:
                responses.append(response)

        publisher = demo.node.create_publisher(KnowledgeQuery, QUERY_TOPIC, qos.KNOWLEDGE)
        subscription = demo.node.create_subscription(KnowledgeResponse, RESPONSE_TOPIC, on_response, qos.KNOWLEDGE)
        _say(name, f"robot of kind I, knows no colour; waiting for {responder} to appear")
        if not demo.spin_until(lambda: _matched(publisher, subscription), deadline):
            _say(name, f"error: no robot on {QUERY_TOPIC} / {RESPONSE_TOPIC} within {timeout:.0f} s")
            return 1
        query = KnowledgeQuery(step=0, seq=1, query_id=query_id, asker=name, x=3.0, y=17.5, colour=colour)
        _say(name, f"asks: query {query_id}, who knows {COLOUR_NAMES[colour]}? "
                   f"(at x={query.x} y={query.y}, step {query.step})")
        if not _ask_until_answered(demo, publisher, query, responses, deadline):
            _say(name, f"error: no answer within {timeout:.0f} s")
            return 1
        learned = _report_answer(demo.node, name, responses[0])
        if learned < 0:
            return 1
        _say(name, f"exchange done in {time.monotonic() - start:.2f} s")
        return 0 if learned == colour else 1


def _matched(publisher: Publisher, subscription: Subscription) -> bool:
    return publisher.get_subscription_count() > 0 and subscription.get_publisher_count() > 0


def _ask_until_answered(demo: _DemoNode, publisher: Publisher, query: Any, responses: list[Any],
                        deadline: float) -> bool:
    """Publish ``query`` until ``responses`` holds an answer (True) or the deadline passes (False)."""
    # Reliable delivery needs both ends matched; until the answer comes,
    # ask again every second (the responder answers each, we take the first).
    while not responses:
        publisher.publish(query)
        if demo.spin_until(lambda: bool(responses), min(deadline, time.monotonic() + 1.0)):
            break
        if time.monotonic() > deadline:
            return False
    return True


def _report_answer(node: Node, name: str, response: Any) -> int:
    """Parse and print the answer and the graph's view of the topics; the colour it handles (-1: none)."""
    from ephem_agent.codec import parse
    from ephem_agent.subtree import handled_colour, subtree_hash
    from ephem_core.errors import SubtreeParseError

    _say(name, f"got an answer from {response.responder} (at x={response.x} y={response.y}): {response.subtree}")
    try:
        tree = parse(response.subtree)
        learned = handled_colour(tree)
    except SubtreeParseError as error:
        _say(name, f"error: the subtree does not parse: {error}")
        return -1
    behaviours = sum(1 for _ in tree.walk())
    _say(name, f"parsed: {behaviours} behaviours handling {COLOUR_NAMES[learned]}, hash "
               f"{subtree_hash(response.subtree)}; it would graft it now")
    topics = dict(node.get_topic_names_and_types())
    for topic in (QUERY_TOPIC, RESPONSE_TOPIC):
        # Topic names are relative (they follow the node's namespace); the graph lists resolved names.
        resolved = node.resolve_topic_name(topic)
        _say(name, f"graph: {resolved} [{', '.join(topics.get(resolved, ['missing']))}]")
    return learned


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="exchange_demo",
        description="Two processes exchange a KnowledgeQuery and its KnowledgeResponse over DDS "
        "(ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE apply as usual).",
    )
    parser.add_argument(
        "--colour", choices=[c.lower() for c in COLOUR_NAMES], default="blue", help="colour to ask for (default: blue)"
    )
    parser.add_argument(
        "--timeout", type=float, default=30.0, help="upper bound of every wait, in seconds (default: 30)"
    )
    parser.add_argument(
        "--role",
        choices=("both", "asker", "responder"),
        default="both",
        help="both (default) starts the responder as a second process and asks it",
    )
    parser.add_argument("--asker-name", default="demo_asker", help=argparse.SUPPRESS)
    parser.add_argument("--responder-name", default="demo_responder", help=argparse.SUPPRESS)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.timeout <= 0:
        parser.error("--timeout must be positive")
    colour = COLOUR_NAMES.index(args.colour.upper())
    if args.role == "responder":
        return run_responder(args.responder_name, args.asker_name, args.timeout)
    if args.role == "asker":
        return run_asker(args.asker_name, args.responder_name, colour, args.timeout)
    return _run_both(args, colour)


def _run_both(args: argparse.Namespace, colour: int) -> int:
    """Start the responder as a second process, ask it, and wait for it to stop."""
    child = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ephem_agent.demo_exchange",
            "--role",
            "responder",
            "--timeout",
            str(args.timeout),
            "--asker-name",
            args.asker_name,
            "--responder-name",
            args.responder_name,
        ],
        env=os.environ.copy(),
    )
    try:
        status = run_asker(args.asker_name, args.responder_name, colour, args.timeout)
        try:
            child_status = child.wait(timeout=args.timeout)
        except subprocess.TimeoutExpired:
            print("[exchange_demo] error: the responder did not stop; killing it", file=sys.stderr, flush=True)
            child.kill()
            child.wait()
            child_status = 1
    except KeyboardInterrupt:
        child.terminate()
        child.wait()
        return 130
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    return status or child_status


if __name__ == "__main__":
    sys.exit(main())
