"""Agents' memory under a flood of 1 MB knowledge messages (issue 15, item 11), against a clean run.

Starts a real trial by hand (two agents processes and the world, with a
trial key, no recorder), waits for its first ``/clock``, then publishes
``--count`` knowledge responses whose subtree is a 1 MB string, back to
back at full rate, on ``/knowledge/response`` (a keyless rogue: each is
refused by its size before it is deserialised). Every agents process's RSS
is sampled every 0.1 s from ``/proc/<pid>/status``; the same trial runs
again without the flood. Prints, per run and process, the RSS at the first
``/clock`` and the peak growth over it, and the flood's rate.

With ``--recorder`` the trial is recorded too, and the recorder's growth is
compared with the agents' (issue 27, item 10: at most 2x); ``--unbounded`` adds
the flood once more with no bound on the recorder's readers, side by side.

Run: ``source scripts/env.sh && nice -n 10 python bench/flood_bench.py [--count 1500] [--iterations 6000] [--recorder [--unbounded]]``
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIG = "ephem/1 seq(" + "x" * (1 << 20) + ")"


def rss_kb(pid: int) -> int:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


class Sampler(threading.Thread):
    def __init__(self, pids: list[int]):
        super().__init__(daemon=True)
        self.pids = pids
        self.peak = dict.fromkeys(pids, 0)
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            for pid in self.pids:
                self.peak[pid] = max(self.peak[pid], rss_kb(pid))
            time.sleep(0.1)


def run(config: Path, condition: str, iterations: int, count: int, env: dict[str, str],
        bag: Path | None = None) -> dict[str, object]:
    """One trial (recorded into ``bag`` if given); with ``count`` > 0 the flood. Returns RSS figures (kB) and the
    flood's rate."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from ephem_core.ros import qos
    from ephem_interfaces.msg import KnowledgeResponse

    common = ["--config", str(config), "--condition", condition, "--iterations", str(iterations)]
    module = [sys.executable, "-m"]
    waits = ["--wait-for-recorder"] if bag is not None else []  # every state writer matched before step 0
    agents = [subprocess.Popen(module + ["ephem_agent.agents_main", *common, "--robots", group,
                                         "--barrier-timeout", "60", *waits], env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL) for group in ("0-4", "5-9")]
    recorder = []
    if bag is not None:
        recorder = [subprocess.Popen(module + ["ephem_analysis.record_main", *common, "--out", str(bag)], env=env,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    world = subprocess.Popen(module + ["ephem_world.world_main", *common, "--command-timeout", "60",
                                       "--recorders", str(len(recorder))],
                             env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    readers = len(agents) + len(recorder)  # one knowledge reader per agents process (its host) and recorder
    rclpy.init(domain_id=int(env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("flood")
    heard = {"clock": False}
    clock = node.create_subscription(Clock, "/clock", lambda m: heard.update(clock=True), qos.RECORDED)
    publisher = node.create_publisher(KnowledgeResponse, "/knowledge/response", qos.KNOWLEDGE)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    pids = [p.pid for p in agents + recorder]
    began = time.monotonic()
    try:
        deadline = time.monotonic() + 120
        # The trial has begun, and this writer is matched to every robot's reader (a reliable
        # writer drops, for a reader, what it published before the match).
        while (not heard["clock"] or publisher.get_subscription_count() < readers) \
                and time.monotonic() < deadline and world.poll() is None:
            executor.spin_once(timeout_sec=0.05)
        matched = publisher.get_subscription_count()
        # Not spun from here on: a reader that is never taken would hold the world's last /clock unacknowledged,
        # and the world waits for that (ACK_WAIT) before it exits.
        node.destroy_subscription(clock)
        before = {pid: rss_kb(pid) for pid in pids}
        sampler = Sampler(pids)
        sampler.start()
        start = time.monotonic()
        message = KnowledgeResponse(step=1, seq=1, query_id=1, responder="robot_0", asker="robot_9", x=1.0, y=1.0,
                                    colour=0, subtree=BIG)
        for _ in range(count):
            publisher.publish(message)
        seconds = time.monotonic() - start
        flood_done_step = world.poll() is None
        world.wait(600)
        trial_end = time.monotonic()
        for process in agents + recorder:
            process.wait(600)
        exits = [time.monotonic() - trial_end, [process.returncode for process in agents + recorder]]
        sampler.stop.set()
        sampler.join()
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for process in [world, *agents, *recorder]:
            if process.poll() is None:
                process.kill()
                process.wait()
    return {"before": before, "growth": {pid: sampler.peak[pid] - before[pid] for pid in pids},
            "seconds": seconds, "rate": count / seconds if seconds > 0 else 0.0, "during_trial": flood_done_step,
            "world": world.returncode, "matched": matched,
            "after_world": exits[0], "exits": exits[1], "wall": trial_end - began}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", type=Path, default=ROOT / "config" / "demo.yaml")
    parser.add_argument("--condition", default="demo")
    parser.add_argument("--iterations", type=int, default=6000)
    parser.add_argument("--count", type=int, default=1500, help="1 MB messages in the flood")
    parser.add_argument("--recorder", action="store_true",
                        help="record the trial too, and compare the recorder's growth with the agents' (issue 27, 10)")
    parser.add_argument("--unbounded", action="store_true",
                        help="with --recorder: the flood once more with every process on ephem's profile as a file "
                             "of the user's own, so the recorder's readers get no bound (the comparison)")
    args = parser.parse_args()
    from ephem_core import trial_key
    from ephem_core.domain_ids import pick_free, try_lock

    domain = pick_free()
    lock = try_lock(domain)  # held to the end: no test or trial lands on this domain meanwhile
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               **{trial_key.KEY_ENV: trial_key.key_text(trial_key.new_key())})
    try:
        with tempfile.TemporaryDirectory() as folder:
            names = ["clean", "flood"] + (["unbounded"] if args.recorder and args.unbounded else [])
            bags = {name: Path(folder) / name if args.recorder else None for name in names}
            results = {"clean": run(args.config, args.condition, args.iterations, 0, env, bags["clean"]),
                       "flood": run(args.config, args.condition, args.iterations, args.count, env, bags["flood"])}
            if "unbounded" in names:
                from ephem_core.ros import fastdds_profile

                plain = dict(env, **{fastdds_profile.ENV: str(fastdds_profile.profile_path())})
                results["unbounded"] = run(args.config, args.condition, args.iterations, args.count, plain,
                                           bags["unbounded"])
            if args.recorder:
                compare_bags(bags)
    finally:
        if lock is not None:
            os.close(lock)
    for name, result in results.items():
        report(name, result, args.count, args.recorder)
    return 0


def compare_bags(bags: dict[str, Path | None]) -> None:
    """What the flood cost the recording: each bag's verdict, and whether its metrics are the clean run's."""
    from ephem_analysis.bags import read_bag

    results = {name: read_bag(path) for name, path in bags.items() if path is not None}
    for name, result in results.items():
        verdict = result.verdict
        status = "complete" if result.complete else "INCOMPLETE"
        print(f"{name:5}: bag {status}, {result.message_count} messages; verdict: "
              f"{'perturbed' if verdict.perturbed else 'clean'}"
              + (f" ({'; '.join(verdict.reasons)[:200]})" if verdict.reasons else ""))
    clean = results["clean"].rows
    for name in [name for name in results if name != "clean"]:
        rows = results[name].rows
        differ = sorted({key for a, b in zip(clean, rows, strict=False) for key in a if a.get(key) != b.get(key)})
        print(f"{name}: metrics rows {'equal to' if rows == clean else 'DIFFERENT from'} the clean run's"
              + (f" (columns {', '.join(differ)}; {len(clean)} and {len(rows)} rows)" if rows != clean else ""))


def report(name: str, result: dict, count: int, recorder: bool) -> None:
    """One run's lines: RSS at the first /clock and peak growth, per process (the recorder last)."""
    before = list(result["before"].values())
    growth = list(result["growth"].values())
    extra = (f"; {count} x 1 MB in {result['seconds']:.1f} s ({result['rate']:.0f} msg/s) to "
             f"{result['matched']} readers, "
             f"{'within' if result['during_trial'] else 'NOT within'} the trial" if name != "clean" else "")
    print(f"{name:5}: RSS at the first /clock {before} kB, peak growth {growth} kB (agents"
          f"{', recorder last' if recorder else ''}); world exit {result['world']} after {result['wall']:.1f} s"
          f"{extra}; the others exited {result['exits']} {result['after_world']:.1f} s after the world")
    if recorder and name != "clean":  # (clean, both grow by a MB or so: no ratio to speak of)
        agents = max(growth[:-1])
        print(f"{name:5}: recorder growth {growth[-1] / 1024:.0f} MB, largest agents growth {agents / 1024:.0f} MB: "
              f"ratio {growth[-1] / max(agents, 1):.2f} (goal <= 2)")

if __name__ == "__main__":
    sys.exit(main())
