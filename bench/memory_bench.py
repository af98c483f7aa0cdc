"""Memory of a robot node's knowledge endpoints against N, with and without ephem's Fast DDS profile.

    scripts/run python bench/memory_bench.py [--robots 100,200] [--profiles default,ephem]

Each run starts two processes of N/2 nodes each (as ``swarm --agent-processes
2`` does), every node with a robot's two knowledge publishers and two
subscriptions (``/knowledge/query``, ``/knowledge/response``, the QoS of
``ephem_core.ros.qos``), waits until every writer has matched all N readers
and every reader all N writers (2 N^2 reliable pairs), and prints each
process's RSS growth per node; ``default`` is Fast DDS's own preallocation,
``ephem`` the profile every ephem process uses (ephem_core.ros.fastdds_profile),
and the ratio of the two. The slope between two N is the cost of one more
robot for every node (the N^2 term). Brains, the observation path and the
interpreter are not in these figures; bench/scale_bench.py reports whole
agents processes.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

MATCH_TIMEOUT = float(os.environ.get("EPHEM_BENCH_MATCH_TIMEOUT", "180"))  # s


def rss_kib() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def child(n: int, part: int) -> int:
    if os.environ.get("EPHEM_BENCH_PROFILE") == "ephem":
        from ephem_core.ros import fastdds_profile

        fastdds_profile.apply()
    import rclpy
    from rclpy.experimental.events_executor import EventsExecutor
    from rclpy.node import Node

    from ephem_core import topics
    from ephem_core.ros import graph, qos
    from ephem_interfaces import msg as ros

    rclpy.init()
    base = rss_kib()
    nodes = []
    began = time.monotonic()
    for i in range(part * (n // 2), (part + 1) * (n // 2)):
        node = Node(f"robot_{i}", start_parameter_services=False, parameter_overrides=[graph.NO_TYPE_DESCRIPTION_SERVICE])
        node.endpoints = [node.create_publisher(ros.KnowledgeQuery, topics.QUERY, qos.KNOWLEDGE),
                          node.create_publisher(ros.KnowledgeResponse, topics.RESPONSE, qos.KNOWLEDGE),
                          node.create_subscription(ros.KnowledgeQuery, topics.QUERY, lambda m: None, qos.KNOWLEDGE),
                          node.create_subscription(ros.KnowledgeResponse, topics.RESPONSE, lambda m: None,
                                                   qos.KNOWLEDGE)]
        nodes.append(node)
    executor = EventsExecutor()
    for node in nodes:
        executor.add_node(node)

    def count(endpoint) -> int:
        return endpoint.get_subscription_count() if hasattr(endpoint, "get_subscription_count") \
            else endpoint.get_publisher_count()

    def matched(endpoint) -> bool:
        return count(endpoint) >= n

    deadline = time.monotonic() + MATCH_TIMEOUT
    while not all(matched(e) for node in nodes for e in node.endpoints) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.2)
    seconds = time.monotonic() - began
    for _ in range(10):  # let the last matches settle
        executor.spin_once(timeout_sec=0.1)
    # Fast DDS sometimes never completes a match under load (seen: 199 of 200): reported, not waited for.
    missing = sum(n - count(e) for node in nodes for e in node.endpoints)
    print(f"{(rss_kib() - base) / len(nodes):.0f} {seconds:.1f} {missing}", flush=True)
    sys.stdin.readline()  # stay until the other process has matched too (its counts include our endpoints)
    return 0


def run(n: int, profile: str, domain: int) -> tuple[float, float, int]:
    """(KiB per node averaged over the two processes, s to match, matches missing at the timeout)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               EPHEM_BENCH_PROFILE=profile)
    for name in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        env.pop(name, None)
    procs = [subprocess.Popen([sys.executable, __file__, "--child", str(n), str(part)], env=env,
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True) for part in (0, 1)]
    outs = [p.stdout.readline().split() for p in procs]  # both matched (or timed out)
    for p in procs:
        p.communicate(timeout=120)
    if any(p.returncode != 0 or len(o) != 3 for p, o in zip(procs, outs, strict=True)):
        raise RuntimeError(f"N={n} {profile}: {outs}")
    return sum(float(o[0]) for o in outs) / 2, max(float(o[1]) for o in outs), sum(int(o[2]) for o in outs)


def main() -> int:
    if sys.argv[1:2] == ["--child"]:
        return child(int(sys.argv[2]), int(sys.argv[3]))
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", default="100,200")
    parser.add_argument("--profiles", default="default,ephem")
    parser.add_argument("--domain-id", type=int, help="default: a free one, held for the run (ephem_core.domain_ids)")
    args = parser.parse_args()
    if args.domain_id is None:
        from ephem_core.domain_ids import pick_free, try_lock

        args.domain_id = pick_free()
        _held = try_lock(args.domain_id)  # noqa: F841 (released when the bench exits)
    sizes = [int(n) for n in args.robots.split(",")]
    profiles = args.profiles.split(",")
    results: dict[tuple[str, int], tuple[float, float, int]] = {}
    print(f"{'profile':<10}{'N':>6}{'KiB per node':>14}{'match s':>10}{'missing':>9}", flush=True)
    for profile in profiles:
        for n in sizes:
            kib, seconds, missing = results[profile, n] = run(n, profile, args.domain_id)
            print(f"{profile:<10}{n:>6}{kib:>14.0f}{seconds:>10.1f}{missing:>9}", flush=True)
    print("\n| profile | N | KiB per node | KiB per node and further robot | to match (s) | matches missing |")
    print("|---|---|---|---|---|---|")
    for profile in profiles:
        for i, n in enumerate(sizes):
            kib, seconds, missing = results[profile, n]
            slope = "–" if i == 0 else f"{(kib - results[profile, sizes[i - 1]][0]) / (n - sizes[i - 1]):.1f}"
            print(f"| {profile} | {n} | {kib:.0f} | {slope} | {seconds:.1f} | {missing} |")
    if "default" in profiles and "ephem" in profiles:
        for n in sizes:
            print(f"N={n}: ephem / default = {results['ephem', n][0] / results['default', n][0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
