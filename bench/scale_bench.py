"""Cost against swarm size: iterations per second and cost per robot-step.

    scripts/run python bench/scale_bench.py [--inproc 50,200,1000,5000] [--ros 50,200,500,1000]
        [--discovery simple,server] [--agent-processes 2]

The arena grows with N so that density stays that of the study (50 robots
and 100 targets in config/defaults.yaml's arena, 79.6 m x 79.6 m); targets = 2 N (5000 targets at N = 5000,
as issue 7 asks, would be the same density rule at 2500 robots: we use 2 N
throughout and say so). Every trial is the study's 45 I : 5 M mix.
Prints, per backend and N: it/s, µs per robot-step, the ratio of that to
N = 50 (goal: within 2x at the largest N), and resident memory per robot
(inproc: growth of this process's RSS when the trial is built, divided by N;
ros: peak RSS of the agents processes divided by N, i.e. per robot node).
On ros, also the start-up time (from launching ``swarm`` to the world's
first step: process start, node creation and DDS discovery), with simple
discovery and with a Fast DDS discovery server (``swarm
--discovery-server``).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def rss_kib(pid: int | str = "self") -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


M_SHARE = 0.1  # the study's 45 I : 5 M
ROS_ITERATIONS: int | None = None


def study_arena() -> tuple[float, float]:
    """The arena of config/defaults.yaml (the study's 50 robots), width and height in m."""
    import yaml

    world = yaml.safe_load((ROOT / "config" / "defaults.yaml").read_text())["world"]
    return float(world["arena_width"]), float(world["arena_height"])


def scaled_yaml(n: int, path: Path, iterations: int, m_share: float | None = None) -> None:
    """An experiment of one condition ``N<n>``: n robots at the study's density and mix."""
    width, height = (side * math.sqrt(n / 50.0) for side in study_arena())
    per = n * 2 // 4
    i_count = n - round(n * (M_SHARE if m_share is None else m_share))
    path.write_text(
        f"extends: {ROOT / 'config' / 'defaults.yaml'}\n"
        f"world: {{arena_width: {width:.3f}, arena_height: {height:.3f}, target_counts: [{per}, {per}, {per}, {per}]}}\n"
        f"trial: {{iterations: {iterations}, robots: {{I: {i_count}, M: {n - i_count}}}, trials: 1}}\n"
        f"conditions: {{N{n}: {{}}}}\n"
    )


def inproc(n: int, tmp: Path) -> tuple[float, float]:
    from ephem_bringup.engine import make_brains, run_trial
    from ephem_core.config import load_experiment
    from ephem_world.lockstep import WorldRunner

    iterations = max(30, min(2000, 200_000 // n))
    config = tmp / f"scale{n}.yaml"
    scaled_yaml(n, config, iterations)
    spec = load_experiment(config).spec(f"N{n}", 0)
    before = rss_kib()
    runner = WorldRunner(spec.world, spec.seed)
    brains = make_brains(spec, runner.robot_seeds)
    per_robot = (rss_kib() - before) / n
    for brain in brains:
        brain.close()
    del brains, runner
    start = time.perf_counter()
    run_trial(spec)
    return iterations / (time.perf_counter() - start), per_robot


START_TIMEOUT: float | None = None
NO_TEARDOWN = False


def ros(n: int, tmp: Path, domain: int, discovery: str = "simple", processes: int = 2) -> tuple[float, float, float]:
    """(it/s, KiB per robot node, start-up seconds) of a ROS trial of N robots."""
    iterations = ROS_ITERATIONS or max(50, min(1000, 50_000 // n))
    config = tmp / f"scale{n}.yaml"
    scaled_yaml(n, config, iterations)
    out = tmp / f"ros{n}{discovery}"
    began, launched = time.monotonic(), time.time()
    proc = subprocess.Popen(
        [sys.executable, "-m", "ephem_bringup.swarm", "--config", str(config), "--out", str(out), "--no-record",
         "--agent-processes", str(processes), "--domain-id", str(domain), "--command-timeout", "60",
         *(["--discovery-server"] if discovery == "server" else []),
         *(["--start-timeout", str(START_TIMEOUT)] if START_TIMEOUT else [])],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    peak, killed = 0, False
    while proc.poll() is None:
        pids = subprocess.run(["pgrep", "-f", f"agents_main.*{config}"], capture_output=True, text=True).stdout.split()
        with contextlib.suppress(FileNotFoundError):
            peak = max(peak, sum(rss_kib(p) for p in pids))
        if NO_TEARDOWN and not killed and "finished" in _read(out / "world.log"):
            # The world is done: kill the agents (by pid) instead of waiting minutes for their nodes to go
            # down (not measured; their Fast DDS shared-memory segments stay behind in /dev/shm).
            for pid in pids:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(int(pid), signal.SIGKILL)
            killed = True
        time.sleep(0.5)
    total = time.monotonic() - began
    log = _read(out / "world.log")
    if proc.returncode != 0 and not (killed and re.search(r"finished \d+ iterations", log)):
        raise RuntimeError(proc.stdout.read())
    found = re.findall(r"finished \d+ iterations in ([\d.]+) s, ([\d.]+) it/s", log)
    seconds, rate = (float(found[-1][0]), float(found[-1][1])) if found else (float("nan"), float("nan"))
    # Start-up: launch to the world's first step, from the stamp of its log line (wall clock). Not the
    # whole run less the stepping: hundreds of robot nodes take minutes to go down after the trial.
    connected = re.findall(r"\[(\d+\.\d+)\] \[world\]: \d+ robots connected", log)
    startup = float(connected[-1]) - launched if connected else total - seconds
    return rate, peak / n, startup


def _read(path: Path) -> str:
    return path.read_text() if path.is_file() else ""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--inproc", default="50,200,1000,5000")
    parser.add_argument("--ros", default="50,200,500,1000")
    parser.add_argument("--discovery", default="simple,server", help="ROS discovery modes: simple, server")
    parser.add_argument("--agent-processes", type=int, default=2)
    parser.add_argument("--domain-id", type=int, help="default: a free one, held for the run (ephem_core.domain_ids)")
    parser.add_argument("--m-share", type=float, default=0.1,
                        help="share of M robots (default the study's 0.1; 0.9 keeps the I robots' first burst "
                             "of queries, each heard by all N nodes, from dominating a short ROS run)")
    parser.add_argument("--ros-iterations", type=int, help="iterations of each ROS trial (default 50000 / N)")
    parser.add_argument("--no-teardown", action="store_true",
                        help="kill the agents processes once the world has finished (their nodes take minutes to "
                             "go down at N >= 500, which is not measured)")
    parser.add_argument("--start-timeout", type=float,
                        help="the world's start-up timeout (swarm --start-timeout; default 60 s + 0.5 s per robot)")
    args = parser.parse_args()
    if args.domain_id is None:  # hold the lock, so no test or other run takes the domain meanwhile
        from ephem_core.domain_ids import pick_free, try_lock

        args.domain_id = pick_free()
        _held = try_lock(args.domain_id)  # noqa: F841 (released when the bench exits)
    global M_SHARE, ROS_ITERATIONS, START_TIMEOUT, NO_TEARDOWN
    M_SHARE, ROS_ITERATIONS, START_TIMEOUT = args.m_share, args.ros_iterations, args.start_timeout
    NO_TEARDOWN = args.no_teardown
    rows = []
    runs = [("inproc", "", n) for n in args.inproc.split(",") if n]
    runs += [("ros", mode, n) for mode in args.discovery.split(",") for n in args.ros.split(",") if n]
    base: dict[tuple[str, str], float] = {}
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        for backend, mode, size in runs:
            n = int(size)
            if backend == "inproc":
                (rate, kib), startup = inproc(n, tmp), float("nan")
            else:
                try:
                    rate, kib, startup = ros(n, tmp, args.domain_id, mode, args.agent_processes)
                except RuntimeError as error:
                    print(f"ros {mode} N={n}: failed\n{str(error)[-2000:]}", flush=True)
                    continue
            cost = 1e6 / (rate * n)
            first = base.setdefault((backend, mode), cost)
            rows.append((backend, mode, n, startup, rate, cost, cost / first, kib))
            print(f"{backend:<7} {mode:<7} N={n:<5} start-up {startup:6.1f} s {rate:9.1f} it/s {cost:8.2f} "
                  f"us/robot-step ratio {cost / first:5.2f}  {kib:8.0f} KiB/robot", flush=True)
    print("\n| backend | discovery | N | start-up (s) | it/s | µs per robot-step | ratio to smallest N "
          "| RSS per robot (KiB) |")
    print("|---|---|---|---|---|---|---|---|")
    for backend, mode, n, startup, rate, cost, ratio, kib in rows:
        start = "–" if startup != startup else f"{startup:.1f}"
        print(f"| {backend} | {mode or '–'} | {n} | {start} | {rate:.1f} | {cost:.2f} | {ratio:.2f} | {kib:.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
