"""Where a ROS step's time goes: the critical path of the batch transport's lockstep, from timeline marks.

    scripts/run python bench/step_timeline.py [--iterations 2000] [--robots 50] [--processes 1]

Runs the inproc engine and one ROS trial (`swarm`, with its recorder) of the
study's 50-robot trial (``--robots N`` scales the arena as in
bench/scale_bench.py), the ROS one with ``EPHEM_TIMELINE`` set
(``ephem_core.ros.timeline``), and prints the mean time of each segment of
a step, split into steps in which an agents process received knowledge
messages (queries and responses, each heard by every robot node of the
process) and quiet ones:

    to the agents             from the world's publish of the observation batch until an agents
                              process's callback has it: the publish, the wake-up, and the knowledge
                              deliveries of the step before, which the process runs first (one
                              Python callback per message and robot node)
    agents: decode + brains   the batch read, every robot stepped (its knowledge publishes apart)
    agents: knowledge publish each query and response, delivered to every local robot node in the publish
    to the world              from the command batch's publish until the world's callback has it (the
                              last agents process's, with several)
    world: apply + sense      the world's step, until it starts publishing the next observations

A segment is measured between two marks of one process, or from one
process's mark to another's (CLOCK_MONOTONIC, one clock per machine). The
first 5 % of the steps (start-up) are left out. Then each process's CPU
time per step over the same steps (sampled every 0.1 s, interpolated): a
step cannot take less than their sum over the machine's CPUs. A step "with knowledge
messages" published some in it or in the step before (whose deliveries run
in it); a quiet one did not. The publish calls (the world's observation
batch, an agents process's command batch) are shown apart: the reader can
have the message, and run, before the call returns.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from bisect import bisect_left, bisect_right
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SEGMENTS = ["to the agents", "agents: decode + brains", "agents: knowledge publish", "to the world",
            "world: apply + sense"]


class Process:
    """One process's timeline: its marks by name (ns, ascending) and its CPU samples."""

    def __init__(self, path: Path):
        data = json.loads(path.read_text())
        self.name: str = data["process"]
        self.marks: dict[str, list[int]] = {}
        for name, ns in data["marks"]:
            self.marks.setdefault(name, []).append(ns)
        for times in self.marks.values():
            times.sort()
        self.cpu: list[tuple[int, int]] = sorted(tuple(sample) for sample in data["cpu"])

    def cpu_at(self, t: int) -> float:
        """The process's CPU time (ns) at monotonic time ``t``, interpolated between two samples."""
        samples = self.cpu
        i = bisect_left(samples, (t, -1))
        if i == 0:
            return float(samples[0][1])
        if i == len(samples):
            return float(samples[-1][1])
        (t0, c0), (t1, c1) = samples[i - 1], samples[i]
        return c0 + (c1 - c0) * (t - t0) / max(1, t1 - t0)


def load(folder: Path) -> tuple[dict[str, list[int]], list[dict[str, list[int]]], list[Process]]:
    """The world's marks, each agents process's, and every process's timeline."""
    processes = [Process(path) for path in sorted(folder.glob("*.json"))]
    world = next((p.marks for p in processes if "world.observations" in p.marks), {})
    agents = [p.marks for p in processes if "agents.observations" in p.marks]
    if not world or not agents:
        raise SystemExit(f"no timeline marks of the world and the agents in {folder}")
    return world, agents, processes


def cpu_per_step(world: dict[str, list[int]], processes: list[Process]) -> dict[str, float]:
    """Each process's CPU ms per step over the steps :func:`steps` reports (the first 5 % left out)."""
    published = world["world.observations"]
    first = len(published) // 20
    if len(published) - first < 2:
        return {}
    t0, t1, count = published[first], published[-1], len(published) - 1 - first
    out: dict[str, float] = {}
    for process in processes:
        name = process.name
        while name in out:
            name += "+"  # a second agents process
        out[name] = (process.cpu_at(t1) - process.cpu_at(t0)) / 1e6 / count
    return out


def first_after(times: list[int], t: int) -> int | None:
    i = bisect_right(times, t)
    return times[i] if i < len(times) else None


def last_before(times: list[int], t: int) -> int | None:
    i = bisect_left(times, t)
    return times[i - 1] if i > 0 else None


def between(times: list[int], a: int, b: int) -> list[int]:
    return times[bisect_left(times, a):bisect_left(times, b)]


def steps(world: dict[str, list[int]], agents: list[dict[str, list[int]]]) -> list[dict[str, float]]:
    """One dict per step: segment -> ms, 'cycle', and the knowledge 'deliveries' and 'publishes' of the step.

    A step runs from the world's start of publishing one observation batch to its start of publishing
    the next: its segments add up to the cycle. The world's publish call itself can outlast the
    agents' take (they run while it returns), so it is reported apart, not as a segment.
    """
    published, observed = world["world.observations"], world["world.observed"]
    commands_in = world.get("world.commands", [])
    out = []
    for k in range(len(published) - 1):
        start, end = published[k], published[k + 1]
        # The agents process whose commands reached the world last finishes the step: its segments count.
        taken_sent = []
        for marks in agents:
            taken = first_after(marks["agents.observations"], start)
            begun = first_after(marks.get("agents.commands", []), taken) if taken is not None else None
            taken_sent.append((marks, taken, begun))
        if any(begun is None or begun > end for _, _, begun in taken_sent):
            continue  # a process without this step's marks (the trial's end)
        marks, taken, begun = max(taken_sent, key=lambda entry: entry[2])
        sent = first_after(marks["agents.commanded"], begun)
        publish = between(marks.get("knowledge.publish", []), taken, begun)
        done = between(marks.get("knowledge.published", []), taken, begun)
        knowledge = sum(b - a for a, b in zip(publish, done, strict=False))  # a mark without its pair at the trial's end counts nothing
        arrived = first_after(commands_in, begun)
        if arrived is None or sent is None or arrived > end:
            continue
        before = out[-1]["publishes"] if out else 0.0
        segment = {
            "to the agents": (taken - start) / 1e6,
            "agents: decode + brains": (begun - taken - knowledge) / 1e6,
            "agents: knowledge publish": knowledge / 1e6,
            "to the world": (arrived - begun) / 1e6,
            "world: apply + sense": (end - arrived) / 1e6,
        }
        segment["cycle"] = sum(segment.values())
        segment["world's publish call"] = (observed[k] - start) / 1e6
        segment["agents' publish call"] = (sent - begun) / 1e6
        # Delivered in the agents processes after this step's commands, until the next step's batch.
        segment["deliveries"] = float(max(len(between(m.get("knowledge.delivery", []), begun,
                                                      first_after(m["agents.observations"], end) or end))
                                          for m in agents))
        segment["publishes"] = float(len(publish))
        segment["quiet"] = float(not publish and not before)  # no knowledge message published in it or before
        out.append(segment)
    return out[len(out) // 20:]


def report(rows: list[dict[str, float]], inproc_ms: float, cpu: dict[str, float] | None = None) -> None:
    groups = [("all steps", rows), ("with knowledge messages", [r for r in rows if not r["quiet"]]),
              ("quiet", [r for r in rows if r["quiet"]])]
    print(f"{'segment (mean ms per step)':<28}" + "".join(f"{label:>26}" for label, _ in groups))
    for name in [*SEGMENTS, "cycle", "world's publish call", "agents' publish call"]:
        cells = [f"{statistics.fmean(r[name] for r in g):.3f}" if g else "-" for _, g in groups]
        print(f"{name:<28}" + "".join(f"{c:>26}" for c in cells))
    cells = [f"{len(g)}" for _, g in groups]
    print(f"{'steps':<28}" + "".join(f"{c:>26}" for c in cells))
    for name in ("deliveries", "publishes"):
        cells = [f"{statistics.fmean(r[name] for r in g):.1f}" if g else "-" for _, g in groups]
        print(f"{'knowledge ' + name + ' per step':<28}" + "".join(f"{c:>26}" for c in cells))
    cycle = statistics.fmean(r["cycle"] for r in rows)
    if cpu:
        total = sum(cpu.values())
        print("CPU ms per step: " + ", ".join(f"{name} {ms:.3f}" for name, ms in sorted(cpu.items()))
              + f"; together {total:.3f}, at least {total / (os.cpu_count() or 1):.3f} ms per step on "
                f"{os.cpu_count()} CPUs")
    print(f"inproc: {inproc_ms:.3f} ms per step; ROS cycle / inproc = {cycle / inproc_ms:.2f}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default=str(ROOT / "config" / "study.yaml"))
    parser.add_argument("--condition", default="T5K")
    parser.add_argument("--iterations", type=int, default=2000)
    parser.add_argument("--robots", type=int, default=50, help="swarm size; other than 50, the arena is scaled")
    parser.add_argument("--processes", type=int, default=1, help="agents processes")
    parser.add_argument("--domain-id", type=int, help="default: a free one, held for the run (ephem_core.domain_ids)")
    args = parser.parse_args()
    if args.domain_id is None:
        from ephem_core.domain_ids import pick_free, try_lock

        args.domain_id = pick_free()
        _held = try_lock(args.domain_id)  # noqa: F841 (released when the bench exits)
    tmp = tempfile.TemporaryDirectory()
    if args.robots != 50:
        sys.path.insert(0, str(ROOT / "bench"))
        from scale_bench import scaled_yaml

        args.config = str(Path(tmp.name) / f"scale{args.robots}.yaml")
        scaled_yaml(args.robots, Path(args.config), args.iterations)
        args.condition = f"N{args.robots}"

    from ephem_bringup.engine import run_trial
    from ephem_core.config import load_experiment
    from ephem_core.ros.timeline import ENV

    spec = load_experiment(args.config).spec(args.condition, 0, args.iterations)
    began = time.perf_counter()
    run_trial(spec)
    inproc_ms = (time.perf_counter() - began) / args.iterations * 1e3
    out, marks = Path(tmp.name) / "run", Path(tmp.name) / "timeline"
    proc = subprocess.run(
        [sys.executable, "-m", "ephem_bringup.swarm", "--config", args.config, "--condition", args.condition,
         "--iterations", str(args.iterations), "--out", str(out), "--agent-processes", str(args.processes),
         "--domain-id", str(args.domain_id), "--command-timeout", "600"],
        capture_output=True, text=True, timeout=3600, env={**os.environ, ENV: str(marks)})
    if proc.returncode != 0:
        print(proc.stdout, proc.stderr)
        return 1
    print(f"trial: {spec.name}, {len(spec.kinds)} robots, {args.iterations} iterations, "
          f"{args.processes} agents process(es), batch transport; load {os.getloadavg()[0]:.1f}")
    world, agents, processes = load(marks)
    report(steps(world, agents), inproc_ms, cpu_per_step(world, processes))
    return 0


if __name__ == "__main__":
    sys.exit(main())
