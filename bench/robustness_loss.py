"""Knowledge% against the knowledge-link loss rate, on the inproc backend.

    python bench/robustness_loss.py [--config config/study.yaml] [--condition T20K]
        [--iterations 10000] [--trials 3] [--losses 0,0.1,0.3,0.5] [--delay 0]
        [--jobs 2] [--out docs/robustness/loss.png]

Every trial of every loss rate uses the same seeds (trial t: base_seed + t),
so the rates differ only by the messages lost (brain.link_loss, decided per
receiving robot, sender, step and seq: docs/robustness.md). Prints a
Markdown table and writes the plot: Knowledge% against iterations per loss
rate (mean and 95 % band over trials), and the final figures against loss.
The inproc and ROS backends give identical rows for a lossy link
(tests/robustness/test_lossy_links.py), so this holds for both.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_one(job: tuple[str, str, int, int, float, float]) -> tuple[float, int, list[dict]]:
    config, condition, trial, iterations, loss, delay = job
    from ephem_bringup.engine import run_trial
    from ephem_core.config import load_experiment

    spec = load_experiment(config).spec(condition, trial, iterations)
    brain = dataclasses.replace(spec.brain, link_loss=loss, link_delay=delay)
    spec = dataclasses.replace(spec, brain=brain)
    return loss, trial, run_trial(spec)


def mean_band(values: list[float]) -> tuple[float, float]:
    """Mean and the half width of its 95 % confidence interval (t for small n)."""
    m = statistics.fmean(values)
    if len(values) < 2:
        return m, 0.0
    t = {2: 12.71, 3: 4.30, 4: 3.18, 5: 2.78, 6: 2.57, 7: 2.45, 8: 2.36, 9: 2.31, 10: 2.26}.get(len(values), 1.96)
    return m, t * statistics.stdev(values) / math.sqrt(len(values))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default=str(ROOT / "config" / "study.yaml"))
    parser.add_argument("--condition", default="T20K")
    parser.add_argument("--iterations", type=int, default=10000)
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--losses", default="0,0.1,0.3,0.5")
    parser.add_argument("--delay", type=float, default=0.0, help="fraction of messages delayed (on top of loss)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", default=str(ROOT / "docs" / "robustness" / "loss.png"))
    args = parser.parse_args()
    losses = [float(x) for x in args.losses.split(",")]
    jobs = [(args.config, args.condition, t, args.iterations, loss, args.delay)
            for loss in losses for t in range(args.trials)]
    start = time.monotonic()
    results: dict[float, list[list[dict]]] = {loss: [] for loss in losses}
    with ProcessPoolExecutor(max(1, args.jobs)) as pool:
        for done, (loss, _trial, rows) in enumerate(pool.map(run_one, jobs), 1):
            results[loss].append(rows)
            print(f"\r{done}/{len(jobs)} trials, {time.monotonic() - start:.0f} s", end="", file=sys.stderr,
                  flush=True)
    print(file=sys.stderr)

    checkpoints = [c for c in (1000, 5000, 10000, 20000) if c <= args.iterations]
    if args.iterations not in checkpoints:
        checkpoints.append(args.iterations)
    header = (["loss"] + [f"Knowledge% at {c}" for c in checkpoints]
              + ["queries", "responses", "grafts", "delivered"])
    print(f"{args.condition} of {Path(args.config).name}, {args.iterations} iterations, {args.trials} trials "
          f"per rate, delay {args.delay}; mean ± 95 % half width\n")
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for loss in losses:
        trials = results[loss]
        cells = [f"{loss:.0%}"]
        for c in checkpoints:
            m, h = mean_band([next(r["knowledge_pct"] for r in rows if r["iteration"] == c) for rows in trials])
            cells.append(f"{m:.1f} ± {h:.1f}")
        for key in ("queries_sent", "responses_sent", "grafted", "delivered"):
            m, h = mean_band([rows[-1][key] for rows in trials])
            cells.append(f"{m:.0f} ± {h:.0f}")
        print("| " + " | ".join(cells) + " |")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (curves, finals) = plt.subplots(1, 2, figsize=(11, 4.2))
    for loss in losses:
        trials = results[loss]
        its = [r["iteration"] for r in trials[0]]
        bands = [mean_band([rows[i]["knowledge_pct"] for rows in trials]) for i in range(len(its))]
        mean = [m for m, _ in bands]
        line, = curves.plot(its, mean, label=f"loss {loss:.0%}")
        curves.fill_between(its, [m - h for m, h in bands], [m + h for m, h in bands], alpha=0.2,
                            color=line.get_color())
    curves.set_xlabel("iteration")
    curves.set_ylabel("Knowledge %")
    curves.set_title(f"{args.condition}: Knowledge% (mean, 95 % band, {args.trials} trials)")
    curves.legend()
    curves.grid(alpha=0.3)
    final = [mean_band([rows[-1]["knowledge_pct"] for rows in results[loss]]) for loss in losses]
    finals.errorbar([100 * x for x in losses], [m for m, _ in final], yerr=[h for _, h in final], marker="o",
                    capsize=4, label=f"Knowledge% at {args.iterations}")
    grafts = [statistics.fmean(rows[-1]["grafted"] for rows in results[loss]) for loss in losses]
    queries = [statistics.fmean(rows[-1]["queries_sent"] for rows in results[loss]) for loss in losses]
    twin = finals.twinx()
    twin.plot([100 * x for x in losses], grafts, "s--", color="tab:green", label="grafts")
    twin.plot([100 * x for x in losses], queries, "^--", color="tab:red", label="queries")
    twin.set_ylabel("per trial")
    finals.set_xlabel("knowledge messages lost (%)")
    finals.set_ylabel("Knowledge %")
    finals.set_title("final figures against loss")
    handles = finals.get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
    labels = finals.get_legend_handles_labels()[1] + twin.get_legend_handles_labels()[1]
    finals.legend(handles, labels, loc="best")
    finals.grid(alpha=0.3)
    fig.tight_layout()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f"\nplot: {out} ({time.monotonic() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
