"""Start-up of the knowledge endpoints against N: how long 2 N^2 reliable pairs take to create and match.

    scripts/run python bench/match_bench.py [--robots 400] [--processes 2] [--variants ephem,...]

Starts ``--processes`` processes of N/P robot nodes each (as ``swarm
--agent-processes P``), every node with a robot's endpoints (its knowledge
publishers and subscriptions on ``/knowledge/query`` and
``/knowledge/response`` with ephem's QoS, its state, latest-state and tree
publishers), and measures, per process, the seconds to create the nodes,
the seconds until every knowledge writer has matched all N readers and
every knowledge reader all N writers, the CPU seconds that took, and the
RSS per node. A variant is a Fast DDS profile or environment (``VARIANTS``
below), so the levers of start-up are measured side by side in one run.
Nothing of a trial runs: this is the matching cost alone; bench/scale_bench.py
measures whole swarms.
"""

from __future__ import annotations

import argparse
import itertools
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MATCH_TIMEOUT = float(os.environ.get("EPHEM_BENCH_MATCH_TIMEOUT", "300"))  # s
ROOT = Path(__file__).resolve().parents[1]


def rss_kib() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def cpu_seconds() -> float:
    times = os.times()
    return times.user + times.system


def count(endpoint) -> int:
    """How many of the topic's other ends this writer or reader has matched."""
    return endpoint.get_subscription_count() if hasattr(endpoint, "get_subscription_count") \
        else endpoint.get_publisher_count()


def robot_nodes(first: int, last: int, order: str, writer_qos, readers) -> list:
    """One node per robot with its four knowledge endpoints (``node.endpoints``, in ``order``) and the
    three recorded/latched writers an agent also has (``node.others``)."""
    import rclpy.node

    from ephem_core import topics
    from ephem_core.ros import graph, qos
    from ephem_interfaces import msg as ros
    from std_msgs.msg import String

    def writers(node) -> list:
        return [node.create_publisher(ros.KnowledgeQuery, topics.QUERY, writer_qos),
                node.create_publisher(ros.KnowledgeResponse, topics.RESPONSE, writer_qos)]

    def subs(node) -> list:
        return [node.create_subscription(ros.KnowledgeQuery, topics.QUERY, lambda m: None, readers),
                node.create_subscription(ros.KnowledgeResponse, topics.RESPONSE, lambda m: None, readers)]

    nodes = []
    for i in range(first, last):
        name = f"robot_{i}"
        node = rclpy.node.Node(name, start_parameter_services=False,
                               parameter_overrides=[graph.NO_TYPE_DESCRIPTION_SERVICE])
        node.endpoints = writers(node) + subs(node) if order == "writers" else subs(node) + writers(node)
        node.others = [node.create_publisher(ros.KnowledgeState, topics.knowledge(name), qos.RECORDED),
                       node.create_publisher(ros.KnowledgeState, topics.knowledge_latest(name), qos.LATCHED),
                       node.create_publisher(String, topics.tree(name), qos.LATCHED)]
        nodes.append(node)
    return nodes


def repair_stuck(nodes: list, n: int, readers) -> int:
    """Make anew every endpoint that matched fewer than n while the graph knows n others (as AgentNode does)."""
    from ephem_core.ros import qos

    repaired = 0
    for node in nodes:
        for j, e in enumerate(node.endpoints):
            writer = hasattr(e, "get_subscription_count")
            topic = e.topic_name
            others = len(node.get_subscriptions_info_by_topic(topic) if writer
                         else node.get_publishers_info_by_topic(topic))
            if count(e) < n and others >= n:
                print(f"repair: {node.get_name()} {topic} {'writer' if writer else 'reader'} matched "
                      f"{count(e)}/{n}, discovered {others}", file=sys.stderr, flush=True)
                if writer:
                    node.destroy_publisher(e)
                    node.endpoints[j] = node.create_publisher(e.msg_type, topic, qos.KNOWLEDGE)
                else:
                    node.destroy_subscription(e)
                    node.endpoints[j] = node.create_subscription(e.msg_type, topic, lambda m: None, readers)
                repaired += 1
    return repaired


def wait_for_matches(executor, nodes: list, n: int, readers) -> tuple[list, int]:
    """Spin until every endpoint matched n others or MATCH_TIMEOUT passed: (endpoints still short, repairs)."""
    deadline = time.monotonic() + MATCH_TIMEOUT
    waiting = [e for node in nodes for e in node.endpoints]
    repair = os.environ.get("EPHEM_BENCH_REPAIR") == "1"  # make a stuck endpoint anew, as AgentNode does
    counts, since, repaired = (), time.monotonic(), 0
    while waiting and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.5)
        waiting = [e for e in waiting if count(e) < n]
        now = time.monotonic()
        if [count(e) for e in waiting] != counts:
            counts, since = [count(e) for e in waiting], now
        elif repair and now - since > 10:
            since = now
            repaired += repair_stuck(nodes, n, readers)
            waiting = [e for node in nodes for e in node.endpoints if count(e) < n]
    return waiting, repaired


def report_short(nodes: list, n: int, order: str) -> None:
    """Name every endpoint short of n matches, with what the graph (discovery) knows of the topic's other ends."""
    from ephem_core import topics

    kinds = ("query writer", "response writer", "query reader", "response reader")
    for node in nodes:
        for kind, e in zip(kinds if order == "writers" else kinds[2:] + kinds[:2], node.endpoints, strict=True):
            if count(e) < n:
                topic = topics.QUERY if kind.startswith("query") else topics.RESPONSE
                known = len(node.get_subscriptions_info_by_topic(topic) if "writer" in kind
                            else node.get_publishers_info_by_topic(topic))
                print(f"short: {node.get_name()} {kind} matched {count(e)}/{n}, discovered {known}",
                      file=sys.stderr, flush=True)


def child(n: int, first: int, last: int) -> int:
    from ephem_core.ros import fastdds_profile

    fastdds_profile.apply()  # leaves a variant's own FASTRTPS_DEFAULT_PROFILES_FILE alone
    import rclpy
    from rclpy.experimental.events_executor import EventsExecutor

    from ephem_core.ros import qos

    rclpy.init()
    base = rss_kib()
    began = time.monotonic()
    readers = qos.knowledge_readers(n)
    writer_qos = qos.KNOWLEDGE
    best_effort = os.environ.get("EPHEM_BENCH_BEST_EFFORT", "")
    if best_effort:  # no reliable state per pair: no timers, no acknacks
        from rclpy.qos import ReliabilityPolicy

        readers = type(readers)(depth=readers.depth, reliability=ReliabilityPolicy.BEST_EFFORT)
        if best_effort == "all":  # else the writers stay reliable (a recorder's reader would still be)
            writer_qos = type(readers)(depth=qos.KNOWLEDGE.depth, reliability=ReliabilityPolicy.BEST_EFFORT)
    order = os.environ.get("EPHEM_BENCH_ORDER", "writers")
    nodes = robot_nodes(first, last, order, writer_qos, readers)
    created = time.monotonic() - began
    executor = EventsExecutor()
    for node in nodes:
        executor.add_node(node)
    waiting, repaired = wait_for_matches(executor, nodes, n, readers)
    seconds = time.monotonic() - began
    cpu = cpu_seconds()
    missing = sum(n - count(e) for e in waiting)
    report_short(nodes, n, order)
    if repaired:
        print(f"repaired {repaired} endpoints", file=sys.stderr, flush=True)
    print(f"{created:.1f} {seconds:.1f} {cpu:.1f} {(rss_kib() - base) / len(nodes):.0f} {missing}", flush=True)
    sys.stdin.readline()  # stay until every process has matched (their counts include our endpoints)
    os._exit(0)  # no node teardown: it is not what is measured, and takes minutes at large N


PROFILE_HEAD = """<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
"""


def profile(writer_times: str = "", reader_times: str = "", participant: str = "", library: str = "") -> str:
    """A Fast DDS profile: ephem's allocation, plus the given <times> and participant settings."""
    text = PROFILE_HEAD
    if participant:
        text += f'    <participant profile_name="p" is_default_profile="true"><rtps>{participant}</rtps></participant>\n'
    text += ('    <data_writer profile_name="w" is_default_profile="true"><topic><resourceLimitsQos>'
             f'<allocated_samples>1</allocated_samples></resourceLimitsQos></topic>{writer_times}</data_writer>\n'
             '    <data_reader profile_name="r" is_default_profile="true"><topic><resourceLimitsQos>'
             f'<allocated_samples>1</allocated_samples></resourceLimitsQos></topic>{reader_times}</data_reader>\n'
             "  </profiles>\n")
    if library:
        text += f"  <library_settings>{library}</library_settings>\n"
    return text + "</dds>\n"


def ms(value: float) -> str:
    return f"<sec>{int(value // 1000)}</sec><nanosec>{int(value % 1000 * 1e6)}</nanosec>"


VARIANTS: dict[str, tuple[str | None, dict[str, str]]] = {
    # name: (profile XML or None for ephem's own, extra environment)
    "ephem": (None, {}),
    "udp": (None, {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}),
    "shm": (None, {"FASTDDS_BUILTIN_TRANSPORTS": "SHM"}),
    "nointra": (profile(library="<intraprocess_delivery>OFF</intraprocess_delivery>"), {}),
    "slowack": (profile(reader_times=f"<times><initialAcknackDelay>{ms(1000)}</initialAcknackDelay>"
                                     f"<heartbeatResponseDelay>{ms(5)}</heartbeatResponseDelay></times>"), {}),
    "slowhb": (profile(writer_times=f"<times><initialHeartbeatDelay>{ms(500)}</initialHeartbeatDelay>"
                                    f"<heartbeatPeriod>{ms(3000)}</heartbeatPeriod></times>"), {}),
    "slowboth": (profile(writer_times=f"<times><initialHeartbeatDelay>{ms(500)}</initialHeartbeatDelay></times>",
                         reader_times=f"<times><initialAcknackDelay>{ms(1000)}</initialAcknackDelay></times>"), {}),
    "subsfirst": (None, {"EPHEM_BENCH_ORDER": "subscriptions"}),
    "repair": (None, {"EPHEM_BENCH_REPAIR": "1"}),
    # The knowledge topics best-effort (ephem's are reliable: the lockstep barrier needs every message):
    # what the reliable pairs' timers and acknacks cost at start-up.
    "besteffort": (None, {"EPHEM_BENCH_BEST_EFFORT": "all"}),
    # Reliable writers, best-effort robot readers: the pairs between robots are best-effort, while a
    # reliable reader (the recorder's) would still get every message.
    "bereaders": (None, {"EPHEM_BENCH_BEST_EFFORT": "readers"}),
}


def run(n: int, processes: int, variant: str, domain: int, tmp: Path) -> list[list[float]]:
    xml, extra = VARIANTS[variant]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", **extra)
    for name in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        env.pop(name, None)
    if xml is not None:
        path = tmp / f"{variant}.xml"
        path.write_text(xml)
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(path)
    bounds = [round(i * n / processes) for i in range(processes + 1)]
    procs = [subprocess.Popen([sys.executable, __file__, "--child", str(n), str(a), str(b)], env=env,
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
             for a, b in itertools.pairwise(bounds)]
    outs = [p.stdout.readline().split() for p in procs]
    for p in procs:
        p.communicate("\n", timeout=120)
    if any(len(o) != 5 for o in outs):
        raise RuntimeError(f"N={n} {variant}: {outs}")
    return [[float(v) for v in o] for o in outs]


def main() -> int:
    if sys.argv[1:2] == ["--child"]:
        return child(*(int(v) for v in sys.argv[2:5]))
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", default="400")
    parser.add_argument("--processes", default="2", help="comma-separated: processes the robots are split into")
    parser.add_argument("--variants", default="ephem", help=f"comma-separated, of {', '.join(VARIANTS)}")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--domain-id", type=int, help="default: a free one, held for the run (ephem_core.domain_ids)")
    args = parser.parse_args()
    if args.domain_id is None:
        from ephem_core.domain_ids import pick_free, try_lock

        args.domain_id = pick_free()
        _held = try_lock(args.domain_id)  # noqa: F841 (released when the bench exits)
    print(f"load average {os.getloadavg()[0]:.1f}", flush=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp_name:
        for _ in range(args.repeat):
            for n in (int(v) for v in args.robots.split(",")):
                for processes in (int(v) for v in args.processes.split(",")):
                    for variant in args.variants.split(","):
                        outs = run(n, processes, variant, args.domain_id, Path(tmp_name))
                        row = (variant, n, processes, max(o[0] for o in outs), max(o[1] for o in outs),
                               sum(o[2] for o in outs), sum(o[3] for o in outs) / len(outs), sum(o[4] for o in outs))
                        rows.append(row)
                        print("{:<10} N={:<5} P={:<2} create {:6.1f} s  matched {:6.1f} s  cpu {:7.1f} s  "
                              "{:6.0f} KiB/node  missing {:.0f}  (load {:.1f})".format(*row, os.getloadavg()[0]),
                              flush=True)
    print("\n| variant | N | processes | create (s) | all matched (s) | CPU (s, all processes) | KiB per node "
          "| matches missing |")
    print("|---|---|---|---|---|---|---|---|")
    for row in rows:
        print("| {} | {} | {} | {:.1f} | {:.1f} | {:.1f} | {:.0f} | {:.0f} |".format(*row))
    return 0


if __name__ == "__main__":
    sys.exit(main())
