"""CPU of one knowledge publish, by who reads it: nobody, a reader in the same process, one in another.

    scripts/run python bench/publish_cost_bench.py [--messages 3000] [--rounds 2]

A robot publishes a signed ``KnowledgeQuery`` (serialised bytes, as
``auth.SignedPublisher`` does) on a KEEP_ALL reliable topic (``qos.KNOWLEDGE``),
in bursts of 10 with a millisecond between them, as a step's messages go
out in lockstep; the publishing thread's CPU (``time.thread_time``) is
summed over the publish calls alone. Each case runs in a process of its
own, with ephem's Fast DDS profile: ``local`` has a reader node in the
publishing process (an agents process's host before it ignored local
endpoints, ``fastdds_profile``), ``remote`` one in a second process (the
recorder, another agents process), ``local+remote`` both, ``ignored`` the
local reader with local endpoints ignored (no match: what an agents process
does now). The cases alternate ``--rounds`` times.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

CASES = ("none", "local", "remote", "local+remote", "ignored")
TOPIC = "/publish_cost"


def _node_with_reader(name: str, counter: list[int]) -> object:
    import rclpy

    from ephem_core.ros import qos
    from ephem_interfaces import msg as ros

    node = rclpy.create_node(name, start_parameter_services=False)
    node.create_subscription(ros.KnowledgeQuery, TOPIC, lambda _: counter.__setitem__(0, counter[0] + 1),
                             qos.KNOWLEDGE, raw=True)
    return node


def reader(seconds: float) -> None:
    """The remote reader: spin until told to stop (or ``seconds``)."""
    import rclpy
    from rclpy.experimental.events_executor import EventsExecutor

    from ephem_core.ros import spin

    spin.init("publish_cost_reader", [])
    executor = EventsExecutor()
    executor.add_node(_node_with_reader("remote_reader", [0]))
    end = time.monotonic() + seconds
    while time.monotonic() < end and rclpy.ok():
        executor.spin_once(timeout_sec=0.1)


def publisher(case: str, messages: int) -> dict[str, float]:
    """One case: the mean publish CPU in µs, and the readers matched."""
    import rclpy
    from rclpy.experimental.events_executor import EventsExecutor
    from rclpy.serialization import serialize_message

    from ephem_core import trial_key
    from ephem_core.ros import qos, spin
    from ephem_interfaces import msg as ros

    spin.init("publish_cost", [], ignore_local_endpoints=case == "ignored")
    node = rclpy.create_node("publisher", start_parameter_services=False)
    topic = node.resolve_topic_name(TOPIC).encode()
    data = trial_key.sign(bytes(16), topic, serialize_message(ros.KnowledgeQuery(step=1, asker="robot_17")))
    pub = node.create_publisher(ros.KnowledgeQuery, TOPIC, qos.KNOWLEDGE)
    executor = EventsExecutor()
    executor.add_node(node)
    if case in ("local", "local+remote", "ignored"):
        executor.add_node(_node_with_reader("local_reader", [0]))
    remote = None
    if "remote" in case:
        remote = subprocess.Popen([sys.executable, __file__, "--reader", "120"], stdin=subprocess.DEVNULL)
    wanted = ("local" in case) + ("remote" in case)
    deadline = time.monotonic() + 20
    while pub.get_subscription_count() < wanted and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    cpu = 0.0
    try:
        for i in range(messages):
            start = time.thread_time()
            pub.publish(data)
            cpu += time.thread_time() - start
            if i % 10 == 9:  # a step's burst: deliver the local events, then a pause
                executor.spin_once(timeout_sec=0)
                time.sleep(0.001)
        matched = pub.get_subscription_count()
    finally:
        if remote is not None:
            remote.terminate()
            remote.wait()
    return {"us": cpu / messages * 1e6, "matched": matched}


def run_case(case: str, messages: int) -> dict[str, float]:
    out = subprocess.run([sys.executable, __file__, "--case", case, "--messages", str(messages)],
                         capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL, env=dict(os.environ))
    if out.returncode != 0:
        raise SystemExit(f"case {case} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=3000)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--case", choices=CASES, help=argparse.SUPPRESS)
    parser.add_argument("--reader", type=float, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.reader is not None:
        reader(args.reader)
        return
    if args.case is not None:
        print(json.dumps(publisher(args.case, args.messages)))
        return
    results: dict[str, list[float]] = {case: [] for case in CASES}
    matched: dict[str, int] = {}
    for _ in range(args.rounds):
        for case in CASES:
            result = run_case(case, args.messages)
            results[case].append(result["us"])
            matched[case] = int(result["matched"])
    print(f"{'readers':16s} {'matched':>7s}  publish CPU, µs (each round)")
    for case in CASES:
        print(f"{case:16s} {matched[case]:7d}  {', '.join(f'{us:.1f}' for us in results[case])}")


if __name__ == "__main__":
    main()
