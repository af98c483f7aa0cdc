"""A trial's wall time under a 30 s flood on /world/observations, against the same trial clean (issue 27, item 5).

    scripts/run python bench/observation_flood_bench.py [--rounds 2] [--duration 30] [--kind both]
        [--config config/demo.yaml] [--agent-processes 2]

Each round runs the trial with ``swarm`` twice, clean and under the flood
(``tests/peers/observation_flood.py``: keyless junk and replayed genuine
batches at full rate, from the trial's first batch for ``--duration``
seconds), alternating which goes first, so both see the same machine. It
prints each run's trial seconds (swarm's "N iterations in S s"), the
flood's rate, whether swarm called the trial perturbed, and the ratio
flooded / clean; the goal is at most 3.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FLOOD = ROOT / "tests" / "peers" / "observation_flood.py"
TRIAL_TIME = re.compile(r"(\d+) iterations in ([0-9.]+) s")


def run(config: Path, agent_processes: int, domain: int, flood: tuple[str, float] | None) -> dict:
    """One swarm trial on ``domain`` (with the flood ``(kind, seconds)`` beside it): its seconds and verdict."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    flooder = None
    if flood is not None:
        flooder = subprocess.Popen([sys.executable, str(FLOOD), "--kind", flood[0], "--duration", str(flood[1])],
                                   env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    with tempfile.TemporaryDirectory() as out:
        done = subprocess.run([str(ROOT / "scripts" / "run"), "swarm", "--config", str(config), "--out", out,
                               "--domain-id", str(domain), "--agent-processes", str(agent_processes)],
                              env=env, capture_output=True, text=True, check=False)
    text = done.stdout + done.stderr
    found = TRIAL_TIME.search(text)
    result = {"seconds": float(found.group(2)) if found else float("nan"), "exit": done.returncode,
              "perturbed": "perturbed" in text}
    if flooder is not None:
        flooder.send_signal(2)
        stdout, _ = flooder.communicate(timeout=60)
        line = next((x for x in stdout.splitlines() if x.startswith("RESULT ")), "RESULT {}")
        result["flood"] = json.loads(line.removeprefix("RESULT "))
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", type=Path, default=ROOT / "config" / "demo.yaml")
    parser.add_argument("--agent-processes", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--duration", type=float, default=30.0, help="seconds of flood")
    parser.add_argument("--kind", choices=("junk", "replay", "both"), default="both")
    parser.add_argument("--domain", type=int, default=88, help="ROS domain of the runs")
    args = parser.parse_args()
    clean, flooded = [], []
    for round_ in range(args.rounds):
        order = [None, (args.kind, args.duration)] if round_ % 2 == 0 else [(args.kind, args.duration), None]
        for flood in order:
            result = run(args.config, args.agent_processes, args.domain, flood)
            (clean if flood is None else flooded).append(result)
            label = "clean  " if flood is None else f"flooded ({args.kind}, {args.duration:g} s)"
            print(f"round {round_ + 1}: {label}: {json.dumps(result)}", flush=True)
    c = statistics.median(r["seconds"] for r in clean)
    f = statistics.median(r["seconds"] for r in flooded)
    print(f"median trial seconds: clean {c:.1f}, flooded {f:.1f}; ratio {f / c:.2f} (goal <= 3); "
          f"every flooded run perturbed: {all(r['perturbed'] for r in flooded)}; "
          f"clean runs exit 0: {all(r['exit'] == 0 for r in clean)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
