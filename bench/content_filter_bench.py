"""Would a DDS content filter cut the knowledge fan-out? One message to N robot nodes of a process, with and without.

    scripts/run python bench/content_filter_bench.py [--robots 50] [--messages 500] [--hearers 2]
        [--message string|log|query|response]

Every robot node of an agents process has its own subscription on the
knowledge topics (issue 14), so one query costs N deliveries, N - 1 of
them for robots out of range. A content filter could keep the Python
callbacks to the robots that can hear it, if the sender named them. This
bench measures what the filter itself costs: N subscriptions in one process
(the agents process's case, intraprocess delivery), a reliable
``std_msgs/String`` naming ``--hearers`` robots, and each subscription
filtered with ``data LIKE '%,<i>,%'``; it prints the publish call and the
whole cost per message (publish plus every delivery's callback), filtered
against unfiltered, alternating ``--rounds`` times.

rclpy (Jazzy) has no content filter API (``create_subscription`` takes
none; it came in a later rclpy), so the filter is set through rcl with
ctypes on the subscription's handle (``rcl_subscription_set_content_filter``),
which rmw_fastrtps supports. Hand-written for the measurement only: ephem
does not filter.

What it found (docs/performance.md, "Session 6"): Fast DDS (2.14, Jazzy)
evaluates a reader's filter on the writer's side by deserialising the
whole sample into a DynamicData, once per filtered reader. For a one-field
String that is about 2-8 µs a reader, but it grows with the type's fields
and array elements: about 25 µs for rcl_interfaces/Log (7 fields), about
38 µs for ephem's KnowledgeQuery and KnowledgeResponse (their uint8[16]
``mac`` alone is 16 elements), more than the Python delivery it saves. A
content-filtered knowledge transport built on this ran
slower than delivering to every robot node; it was not kept.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import sys
import time

RELIABLE_DEPTH = 64


def rcl() -> ctypes.CDLL:
    lib = ctypes.CDLL(os.path.join(sys.prefix, "lib", "librcl.so"))
    lib.rcl_subscription_content_filter_options_init.argtypes = [
        ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t, ctypes.POINTER(ctypes.c_char_p), ctypes.c_void_p]
    lib.rcl_subscription_set_content_filter.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    lib.rcl_subscription_content_filter_options_fini.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    lib.rcl_subscription_is_cft_enabled.argtypes = [ctypes.c_void_p]
    lib.rcl_subscription_is_cft_enabled.restype = ctypes.c_bool
    return lib


def set_filter(lib: ctypes.CDLL, subscription, expression: str, parameters: list[str]) -> bool:
    pointer = subscription.handle.pointer
    options = ctypes.create_string_buffer(256)  # rcl_subscription_content_filter_options_t (64 bytes), zeroed
    argv = (ctypes.c_char_p * len(parameters))(*[p.encode() for p in parameters])
    if lib.rcl_subscription_content_filter_options_init(pointer, expression.encode(), len(parameters), argv, options):
        raise RuntimeError("rcl_subscription_content_filter_options_init failed")
    try:
        if lib.rcl_subscription_set_content_filter(pointer, options):
            raise RuntimeError("rcl_subscription_set_content_filter failed")
    finally:
        lib.rcl_subscription_content_filter_options_fini(pointer, options)
    return bool(lib.rcl_subscription_is_cft_enabled(pointer))


def sample(kind: str, names: str, k: int):
    """One message of ``kind`` whose filtered string field names ``names`` (ephem's: the asker field)."""
    from std_msgs.msg import String

    from ephem_interfaces import msg as ros

    if kind == "string":
        return String(data=f"{names}" + "x" * 150)  # ~ a query's size
    if kind == "log":  # seven fields, no array
        from rcl_interfaces.msg import Log

        return Log(level=10, name=names, msg="x" * 100, file="agent_node.py", function="step", line=3)
    if kind == "query":
        return ros.KnowledgeQuery(step=k, seq=1, query_id=k, asker=names, x=1.5, y=2.5, colour=1)
    subtree = "ephem/1 (seq (cond colour=1) (act fetch colour=1) (act carry zone=1))" * 3  # ~ a real one's length
    return ros.KnowledgeResponse(step=k, seq=1, query_id=k, responder="robot_4", asker=names, x=1.5, y=2.5,
                                 colour=1, subtree=subtree)


def run(robots: int, messages: int, hearers: int, filtered: bool, kind: str = "string") -> tuple[float, float, int]:
    """(publish µs, all-in µs per message, deliveries) with a fresh context."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from ephem_interfaces import msg as ros

    from rcl_interfaces.msg import Log

    msg_type = {"string": String, "log": Log, "query": ros.KnowledgeQuery, "response": ros.KnowledgeResponse}[kind]
    field = {"string": "data", "log": "name"}.get(kind, "asker")
    rclpy.init()
    try:
        qos = QoSProfile(depth=RELIABLE_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        nodes = [Node(f"robot_{i}", start_parameter_services=False) for i in range(robots)]
        got = [0]

        def delivered(_message: bytes) -> None:
            got[0] += 1

        subscriptions = [node.create_subscription(msg_type, "/knowledge/query", delivered, qos, raw=True)
                         for node in nodes]
        if filtered:
            lib = rcl()
            if not all(set_filter(lib, s, f"{field} LIKE %0", [f"'%,{i},%'"]) for i, s in enumerate(subscriptions)):
                raise RuntimeError("content filter not enabled (rmw without content filtered topics?)")
        publisher = nodes[0].create_publisher(msg_type, "/knowledge/query", qos)
        executor = EventsExecutor()
        for node in nodes:
            executor.add_node(node)
        deadline = time.monotonic() + 60
        while publisher.get_subscription_count() < robots and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        each = hearers if filtered else robots
        publish = 0.0
        began = time.perf_counter()
        for k in range(messages):
            names = ",".join(str((k + 7 * j) % robots) for j in range(hearers))
            data = serialize_message(sample(kind, f",{names},", k))
            start = time.perf_counter()
            publisher.publish(data)
            publish += time.perf_counter() - start
            wait = time.monotonic() + 5
            while got[0] < (k + 1) * each and time.monotonic() < wait:
                executor.spin_once(timeout_sec=0.5)
        total = time.perf_counter() - began
        executor.shutdown()
        return publish / messages * 1e6, total / messages * 1e6, got[0]
    finally:
        rclpy.try_shutdown()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", type=int, default=50)
    parser.add_argument("--messages", type=int, default=500)
    parser.add_argument("--hearers", type=int, default=2, help="robots named by each message (distinct)")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--message", default="string", choices=("string", "log", "query", "response"),
                        help="what is sent: a String of a query's size, an rcl_interfaces/Log (7 fields), or "
                             "ephem's KnowledgeQuery/Response (filtered on the asker field, as if it named hearers)")
    args = parser.parse_args()
    print(f"{args.robots} robot nodes in one process, {args.messages} messages, {args.message} messages naming {args.hearers} robots each; "
          f"load {os.getloadavg()[0]:.1f}")
    print(f"{'subscriptions':<14}{'publish µs':>12}{'per message µs':>16}{'deliveries':>12}")
    for _ in range(args.rounds):
        for filtered in (False, True):
            publish, total, got = run(args.robots, args.messages, args.hearers, filtered, args.message)
            print(f"{'filtered' if filtered else 'unfiltered':<14}{publish:>12.0f}{total:>16.0f}{got:>12}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
