"""The study's trials on the local pool against a local 2-worker Dask cluster, side by side.

    scripts/run python bench/cluster_bench.py [--trials N] [--iterations N] [--rounds N] [--workers N]

Runs the same `sweep config/study.yaml` (no analysis: it is the same for
both) into fresh folders with `--jobs W` and with `--dask local:W`,
alternating them `--rounds` times so that both see the same load, and
prints each wall time (the whole command: the Dask one includes starting
and closing its LocalCluster) and CPU time (the sweep and all its
processes: what the runner costs, less sensitive than wall time to what
else the machine runs), and the ratios Dask / local. Without
`--trials` and `--iterations` it is the full study (110 trials x 20000
iterations, about 15 min a run on two quiet cores). It also checks that
both runs gave the same bags (their metrics rows).
"""

from __future__ import annotations

import argparse
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "config" / "study.yaml"


def sweep(out: Path, runner: list[str], trials: int | None, iterations: int | None) -> tuple[float, float]:
    """(wall seconds, CPU seconds of the sweep and every process it started)."""
    command = [sys.executable, "-m", "ephem_bringup.sweep", str(STUDY), "--out", str(out), "--no-analysis", *runner]
    if trials is not None:
        command += ["--trials", str(trials)]
    if iterations is not None:
        command += ["--iterations", str(iterations)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def same_rows(a: Path, b: Path) -> bool:
    from ephem_analysis.bags import read_bag

    bags = sorted(p.parent.relative_to(a) for p in a.glob("*/*_trial*/metadata.yaml"))
    return bool(bags) and all(read_bag(a / bag).rows == read_bag(b / bag).rows for bag in bags)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, help="trials per condition (default: the study's 10)")
    parser.add_argument("--iterations", type=int, help="iterations per trial (default: the study's 20000)")
    parser.add_argument("--rounds", type=int, default=1, help="alternations of the two runners (default: 1)")
    parser.add_argument("--workers", type=int, default=2, help="--jobs and Dask workers (default: 2)")
    args = parser.parse_args()
    runners = {"local pool": ["--jobs", str(args.workers)], "dask local": ["--dask", f"local:{args.workers}"]}
    times: dict[str, list[float]] = {name: [] for name in runners}
    cpu: dict[str, list[float]] = {name: [] for name in runners}
    with tempfile.TemporaryDirectory() as tmp:
        for round_ in range(args.rounds):
            for name, runner in (runners.items() if round_ % 2 == 0 else reversed(runners.items())):
                out = Path(tmp) / f"{name.replace(' ', '_')}{round_}"
                seconds, cpu_seconds = sweep(out, runner, args.trials, args.iterations)
                times[name].append(seconds)
                cpu[name].append(cpu_seconds)
                print(f"round {round_ + 1}: {name:10} {seconds:7.1f} s wall, {cpu_seconds:7.1f} s CPU", flush=True)
        equal = same_rows(Path(tmp) / "local_pool0", Path(tmp) / "dask_local0")
    local, dask = statistics.median(times["local pool"]), statistics.median(times["dask local"])
    local_cpu, dask_cpu = statistics.median(cpu["local pool"]), statistics.median(cpu["dask local"])
    print(f"median wall time: local pool (--jobs {args.workers}) {local:.1f} s, Dask LocalCluster "
          f"(local:{args.workers}) {dask:.1f} s; Dask / local = {dask / local:.2f}")
    print(f"median CPU time: local pool {local_cpu:.1f} s, Dask {dask_cpu:.1f} s; Dask / local = "
          f"{dask_cpu / local_cpu:.2f}; same bags: {equal}")
    return 0 if equal else 1


if __name__ == "__main__":
    sys.exit(main())
