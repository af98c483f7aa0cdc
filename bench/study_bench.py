"""How long the full study takes on inproc, and what parallel trials buy on this machine.

    scripts/run python bench/study_bench.py [--iterations 4000] [--conditions T1K,BL]
    scripts/run python bench/study_bench.py --baseline ../ephem-base [--rounds 3]

Times trials of the study's conditions (engine + bag writer, as `sweep` runs
them), then two trials at once in two processes, and extrapolates the
110-trial study's wall time for `--jobs 1` and `--jobs 2` from them (the
conditions cost about the same per iteration). The measured figure of record
is the real sweep's wall time (docs/performance.md); this bench explains it.

``--baseline DIR`` compares with the code of another checkout (e.g.
``git worktree add --detach ../ephem-base <commit>``): each round runs every
condition once with each code, in fresh processes, alternating which goes
first, so both see the same machine; it prints both per-iteration costs side
by side, their ratio, and each one's extrapolated study wall time.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STUDY_STEPS = 110 * 20000
PACKAGES = ("ephem_core", "ephem_agent", "ephem_world", "ephem_analysis", "ephem_bringup")

# One trial, timed from the bag's creation to its close; run with a checkout's
# packages first on sys.path, so the same script times old code and new.
TRIAL = """
import json, sys, tempfile, time
from pathlib import Path
from ephem_analysis.bags import BagWriter, typestore
from ephem_bringup.engine import run_trial
from ephem_core.config import load_experiment
typestore()  # once per process, as in a sweep's worker: not part of a trial
config, condition, trial, iterations = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
spec = load_experiment(config).spec(condition, trial, iterations)
with tempfile.TemporaryDirectory() as folder:
    start, cpu = time.perf_counter(), time.process_time()
    with BagWriter(Path(folder) / "bag", spec.to_dict()) as writer:
        rows = run_trial(spec, sinks=[writer])
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
print(json.dumps({"seconds": seconds, "cpu": cpu, "last_row": rows[-1]}))
"""


def one_trial(args: tuple[int, int, str]) -> float:
    iterations, trial, folder = args
    from ephem_analysis.bags import BagWriter
    from ephem_bringup.engine import run_trial
    from ephem_core.config import load_experiment

    spec = load_experiment(ROOT / "config" / "study.yaml").spec("T5K", trial, iterations)
    start = time.perf_counter()
    with BagWriter(Path(folder) / f"bag{trial}", spec.to_dict()) as writer:
        run_trial(spec, sinks=[writer])
    return time.perf_counter() - start


def trial_in(checkout: Path, condition: str, iterations: int) -> tuple[float, float, dict[str, float]]:
    """(wall seconds, CPU seconds, last metrics row) of one trial run by ``checkout``'s code in a fresh process."""
    paths = [str(checkout / "src" / package) for package in PACKAGES]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(paths + [os.environ.get("PYTHONPATH", "")]))
    # Each checkout's bags use its own .msg files (ephem_analysis.bags.types.msg_dir falls back to
    # the source tree when the ament index has no ephem_interfaces): an older commit's messages
    # may have fewer fields than the workspace's build.
    prefixes = env.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(p for p in prefixes if Path(p).name != "ephem_interfaces")
    done = subprocess.run([sys.executable, "-c", TRIAL, str(ROOT / "config" / "study.yaml"), condition, "0",
                           str(iterations)], env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"error: the trial in {checkout} failed:\n{done.stderr.strip()}")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    return result["seconds"], result["cpu"], result["last_row"]


def compare(baseline: Path, conditions: list[str], iterations: int, rounds: int) -> None:
    codes = {"baseline": baseline, "this": ROOT}
    # per code, per condition: (wall, CPU) seconds per iteration of each round
    times: dict[str, dict[str, list[tuple[float, float]]]] = {code: {c: [] for c in conditions} for code in codes}
    loads = [os.getloadavg()[0]]
    for round_ in range(rounds):
        for condition in conditions:
            order = list(codes) if round_ % 2 == 0 else list(reversed(codes))
            rows = {}
            for code in order:
                wall, cpu, rows[code] = trial_in(codes[code], condition, iterations)
                times[code][condition].append((wall / iterations, cpu / iterations))
            if rows["baseline"] != rows["this"]:
                raise SystemExit(f"error: {condition}: the two codes' metrics differ:\n{rows}")
        loads.append(os.getloadavg()[0])
    print(f"{iterations} iterations per trial, {rounds} rounds; load average (1 min) "
          f"{min(loads):.1f}-{max(loads):.1f} during the run")
    print("| condition | baseline ms/it (CPU) | this ms/it (CPU) | speed-up wall | speed-up CPU |")
    print("|---|---|---|---|---|")
    best = {code: {c: (min(w for w, _ in times[code][c]), min(u for _, u in times[code][c])) for c in conditions}
            for code in codes}
    for condition in conditions + ["mean"]:
        if condition == "mean":
            b = tuple(statistics.fmean(best["baseline"][c][k] for c in conditions) for k in (0, 1))
            t = tuple(statistics.fmean(best["this"][c][k] for c in conditions) for k in (0, 1))
        else:
            b, t = best["baseline"][condition], best["this"][condition]
        print(f"| {condition} | {b[0] * 1e3:.3f} ({b[1] * 1e3:.3f}) | {t[0] * 1e3:.3f} ({t[1] * 1e3:.3f}) | "
              f"{b[0] / t[0]:.2f}x | {b[1] / t[1]:.2f}x |")
        if condition == "mean":
            means = {"baseline": b, "this": t}
    print("(the quickest of the rounds; wall and, in brackets, the trial process's CPU time; "
          "metrics of the two codes equal in every trial)")
    for code in codes:
        wall, cpu = means[code]
        print(f"study (110 x 20000 iterations) extrapolated with {code}: --jobs 1 {STUDY_STEPS * wall / 60:.1f} min; "
              f"CPU {STUDY_STEPS * cpu / 60:.1f} min, so --jobs 2 >= {STUDY_STEPS * cpu / 2 / 60:.1f} min on 2 cores")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--iterations", type=int, default=4000)
    parser.add_argument("--baseline", type=Path, help="a checkout of other code to compare with, side by side")
    parser.add_argument("--conditions", default="T1K,BL", help="with --baseline: the study's conditions to run")
    parser.add_argument("--rounds", type=int, default=3, help="with --baseline: rounds of every condition")
    args = parser.parse_args()
    n = args.iterations
    if args.baseline is not None:
        if not (args.baseline / "src" / "ephem_core").is_dir():
            print(f"error: {args.baseline}: not a checkout of ephem (no src/ephem_core)", file=sys.stderr)
            return 2
        compare(args.baseline.resolve(), args.conditions.split(","), n, args.rounds)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        alone = one_trial((n, 0, tmp))
        context = multiprocessing.get_context("spawn")
        with context.Pool(2) as pool:
            start = time.perf_counter()
            pool.map(one_trial, [(n, 1, tmp), (n, 2, tmp)])
            both = time.perf_counter() - start
    per_step = alone / n
    speedup = 2 * alone / both
    print(f"one trial alone: {per_step * 1e3:.3f} ms per iteration ({n / alone:.0f} it/s)")
    print(f"two trials at once: {both:.1f} s for 2 x {n} iterations; speed-up of 2 processes: {speedup:.2f}x")
    print(f"study (110 trials x 20000 iterations), extrapolated: --jobs 1 {STUDY_STEPS * per_step / 60:.1f} min, "
          f"--jobs 2 {STUDY_STEPS * per_step / speedup / 60:.1f} min (goal: 10 min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
