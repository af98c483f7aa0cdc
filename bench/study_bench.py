"""How long the full study takes on inproc, and what parallel trials buy on this machine.

    scripts/run python bench/study_bench.py [--iterations 4000]

Times one T5K trial alone (engine + bag writer, as `sweep` runs it), then two
trials at once in two processes, and extrapolates the 110-trial study's wall
time for `--jobs 1` and `--jobs 2` from them (the conditions cost about the
same per iteration). The measured figure of record is the real sweep's wall
time (docs/performance.md); this bench explains it: it prints the speed-up
two processes give here, which is what limits `--jobs 2`.
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STUDY_STEPS = 110 * 20000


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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--iterations", type=int, default=4000)
    args = parser.parse_args()
    n = args.iterations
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
