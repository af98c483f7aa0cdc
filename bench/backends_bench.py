"""ROS backend against inproc, side by side in one run, on the study's 50-robot trial.

    scripts/run python bench/backends_bench.py [--iterations 2000] [--processes 1,2] [--robots 50]
        [--transports batch,per-robot] [--discovery-server]

Prints iterations per second of: the inproc engine; the ROS backend with the
agents in 1, 2, ... processes (world and recorder in their own processes);
and each ROS figure's ratio to inproc (goal of issue 14: within 2x at
N = 50, 3x at N = 200), for each transport. ``--robots N`` scales the
study's arena with N (the density rule of bench/scale_bench.py). Each ROS run is a full `swarm` trial with a recorder, timed
from the world's first step to its last. Reported beside it: the start-up
(launch to the world's first step, from the stamp of its "robots connected"
line) and the end (its last step to the end of every process: the
recorder's drain and the nodes' teardown). Also checks that every ROS run's metrics equal inproc's, and prints its bag's
verdict (``clean``, or why not: an incomplete or perturbed bag says so; its row is still
printed, its logs kept, and the bench exits 1; so does a run whose metrics differ, after naming the first
row and keys that do).
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import shutil
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default=str(ROOT / "config" / "study.yaml"))
    parser.add_argument("--condition", default="T5K")
    parser.add_argument("--iterations", type=int, default=2000)
    parser.add_argument("--processes", default="1,2", help="agent process counts to try")
    parser.add_argument("--domain-id", type=int, help="default: a free one, held for the run (ephem_core.domain_ids)")
    parser.add_argument("--robots", type=int, default=50, help="swarm size; other than 50, the arena is scaled")
    parser.add_argument("--transports", default="batch", help="ROS transports to try, e.g. batch,per-robot")
    parser.add_argument("--discovery-server", action="store_true", help="swarm --discovery-server")
    args = parser.parse_args()
    if args.domain_id is None:  # hold the lock, so no test or other run takes the domain meanwhile
        from ephem_core.domain_ids import pick_free, try_lock

        args.domain_id = pick_free()
        _held = try_lock(args.domain_id)  # noqa: F841 (released when the bench exits)
    tmp_config = tempfile.TemporaryDirectory()
    if args.robots != 50:
        sys.path.insert(0, str(ROOT / "bench"))
        from scale_bench import scaled_yaml

        args.config = str(Path(tmp_config.name) / f"scale{args.robots}.yaml")
        scaled_yaml(args.robots, Path(args.config), args.iterations)
        args.condition = f"N{args.robots}"

    from ephem_analysis.bags import read_bag
    from ephem_core.cli import EXIT_NOT_CLEAN
    from ephem_bringup.engine import run_trial
    from ephem_core.config import load_experiment

    spec = load_experiment(args.config).spec(args.condition, 0, args.iterations)
    start = time.perf_counter()
    inproc_rows = run_trial(spec)
    inproc = args.iterations / (time.perf_counter() - start)
    print(f"trial: {spec.name}, {len(spec.kinds)} robots, {args.iterations} iterations")
    print(f"{'backend':<40}{'it/s':>10}{'ratio to inproc':>18}{'start-up s':>12}{'end s':>8}{'metrics':>10}  bag")
    print(f"{'inproc':<40}{inproc:>10.1f}{1.0:>18.2f}{'':>12}{'':>8}{'':>10}")
    runs = [(t, int(c)) for t in args.transports.split(",") for c in args.processes.split(",")]
    failed = False
    for transport, count in runs:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp)
            began, launched = time.perf_counter(), time.time()
            proc = subprocess.run(
                [sys.executable, "-m", "ephem_bringup.swarm", "--config", args.config, "--condition", args.condition,
                 "--iterations", str(args.iterations), "--out", str(out), "--agent-processes", str(count),
                 "--domain-id", str(args.domain_id), "--transport", transport, "--command-timeout", "600",
                 *(["--discovery-server"] if args.discovery_server else [])],
                capture_output=True, text=True, timeout=3600,
            )
            total = time.perf_counter() - began
            if proc.returncode != 0:
                print(proc.stdout, proc.stderr, f"(logs kept in {keep(out)})")
                if proc.returncode != EXIT_NOT_CLEAN:
                    return 1
                failed = True  # a bag that is not clean: its row still says how fast, and its verdict why
            log = (out / "world.log").read_text()
            found = re.findall(r"finished \d+ iterations in ([\d.]+) s, ([\d.]+) it/s", log)
            seconds, rate = (float(found[-1][0]), float(found[-1][1])) if found else (total, args.iterations / total)
            connected = re.findall(r"\[(\d+\.\d+)\] \[world\]: \d+ robots connected", log)
            startup = float(connected[-1]) - launched if connected else float("nan")
            end = total - seconds - startup
            result = read_bag(out / spec.name)
            same = result.rows == inproc_rows
            if not same:
                print(f"metrics differ: {first_difference(inproc_rows, result.rows)} (bag and logs kept in "
                      f"{keep(out)})", flush=True)
                failed = True
            label = f"ros {transport}, agents in {count} process{'es' if count > 1 else ''}"
            print(f"{label:<40}{rate:>10.1f}{inproc / rate:>18.2f}{startup:>12.1f}{end:>8.1f}"
                  f"{'equal' if same else 'DIFFER':>10}  {'clean' if result.clean else result.verdict.reasons}",
                  flush=True)
    return 1 if failed else 0


def keep(out: Path) -> Path:
    """A copy of a run's folder (bag, logs) that outlives the temporary one."""
    kept = Path(tempfile.mkdtemp(prefix="backends_bench_failed_"))
    shutil.copytree(out, kept, dirs_exist_ok=True)
    return kept


def first_difference(expected: list[dict[str, float]], got: list[dict[str, float]]) -> str:
    """Where two trials' metrics rows part: the first row that differs, and its keys that do."""
    if len(expected) != len(got):
        return f"{len(got)} rows, inproc {len(expected)}"
    for row, (a, b) in enumerate(zip(expected, got, strict=True)):
        keys = sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))
        if keys:
            return f"row {row}: " + ", ".join(f"{k} (inproc {a.get(k)}, ros {b.get(k)})" for k in keys[:8])
    return "none"


if __name__ == "__main__":
    sys.exit(main())
