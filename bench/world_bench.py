"""Iterations per second of the world core alone (no brains, no ROS).

One iteration = ``World.observations`` + ``World.apply`` for every robot.
Commands are random (speed, turn; a pick of the nearest visible target now
and then, a drop now and then); building them is *not* timed, only the two
world calls are.

Sizes: N = 50, 200, 1000 robots with 100 targets for N = 50 and 2 N above.
Two arena rules:

* ``density``: the arena grows with N (side 20 m * sqrt(N / 50)), so each
  robot sees about as many neighbours at every N; this measures scaling.
* ``fixed``: the default 20 m x 20 m arena at every N, so neighbour counts
  (and observation sizes) grow with N.

Per-step costs are medians over batches of 10 steps, so other processes on
the machine disturb them little. Prints a table and, per rule, the ratio of
the cost per robot-step at N = 1000 to that at N = 50 (1.0 = perfectly
linear; with the density rule a brute-force O(N^2) neighbour search would
approach 20).

Run: ``PYTHONPATH=src/ephem_agent:src/ephem_world python bench/world_bench.py``
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

_ROOT = Path(__file__).resolve().parents[1]
for _pkg in ("ephem_agent", "ephem_world"):
    _path = str(_ROOT / "src" / _pkg)
    if _path not in sys.path:
        sys.path.insert(0, _path)

import numpy as np  # noqa: E402

from ephem_core.messages import ACTION_DROP, ACTION_PICK, NO_TARGET, Command  # noqa: E402
from ephem_core.config.world import WorldConfig  # noqa: E402
from ephem_core.seeding import trial_seeds  # noqa: E402
from ephem_world.world import World  # noqa: E402


def n_targets_for(n: int) -> int:
    return 100 if n == 50 else 2 * n


def make_config(n: int, rule: str) -> WorldConfig:
    side = 20.0 * math.sqrt(n / 50.0) if rule == "density" else 20.0
    per_colour = n_targets_for(n) // 4
    return WorldConfig(
        arena_width=side,
        arena_height=side,
        n_robots=n,
        target_counts=(per_colour,) * 4,
    )


def random_commands(obs, step: int, rng: np.random.Generator) -> list[Command]:
    n = len(obs)
    lin = rng.uniform(0.0, 1.2, n).tolist()
    ang = rng.uniform(-3.5, 3.5, n).tolist()
    u = rng.random(n).tolist()
    out = []
    for i, o in enumerate(obs):
        if o.carrying != NO_TARGET and u[i] < 0.01:
            out.append(Command(step, lin[i], ang[i], ACTION_DROP))
        elif o.carrying == NO_TARGET and o.target_ids and u[i] < 0.3:
            out.append(Command(step, lin[i], ang[i], ACTION_PICK, o.target_ids[0]))
        else:
            out.append(Command(step, lin[i], ang[i]))
    return out


def bench(n: int, rule: str, seconds: float, seed: int, batch: int = 10) -> dict:
    """Run for ``seconds``; per-step costs are the median over batches of ``batch`` steps
    (robust to other processes sharing the cores)."""
    cfg = make_config(n, rule)
    world_rng, robot_seeds = trial_seeds(seed, n)
    world = World(cfg, world_rng)
    rng = np.random.default_rng(robot_seeds[0])
    obs_batches: list[float] = []
    apply_batches: list[float] = []
    seen = samples = steps = 0
    wall0 = time.perf_counter()
    while len(obs_batches) < 3 or time.perf_counter() - wall0 < seconds:
        t_obs = t_apply = 0.0
        for _ in range(batch):
            t0 = time.perf_counter()
            obs = world.observations(steps, 0)
            t1 = time.perf_counter()
            cmds = random_commands(obs, steps, rng)
            t2 = time.perf_counter()
            world.apply(steps, cmds)
            t3 = time.perf_counter()
            t_obs += t1 - t0
            t_apply += t3 - t2
            steps += 1
        obs_batches.append(t_obs / batch)
        apply_batches.append(t_apply / batch)
        seen += sum(len(o.target_ids) + len(o.robot_xy) // 2 for o in obs)
        samples += n
    per_step = float(np.median(np.add(obs_batches, apply_batches)))
    return {
        "n": n,
        "targets": cfg.n_targets,
        "side": cfg.arena_width,
        "steps": steps,
        "it_s": 1.0 / per_step,
        "us_step": 1e6 * per_step,
        "us_obs": 1e6 * float(np.median(obs_batches)),
        "us_apply": 1e6 * float(np.median(apply_batches)),
        "us_robot": 1e6 * per_step / n,
        "seen": seen / samples,
        "delivered": world.n_delivered,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[50, 200, 1000])
    parser.add_argument("--rule", choices=["density", "fixed", "both"], default="both")
    parser.add_argument("--seconds", type=float, default=3.0, help="time budget per size")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    if any(n <= 0 for n in args.sizes) or args.seconds <= 0:
        parser.error("sizes and --seconds must be positive")
    rules = ["density", "fixed"] if args.rule == "both" else [args.rule]
    for rule in rules:
        print(f"\narena rule: {rule}")
        print(
            f"{'N':>5} {'targets':>7} {'arena m':>7} {'steps':>6} {'it/s':>8} "
            f"{'us/step':>8} {'obs us':>8} {'apply us':>8} {'us/robot':>8} {'seen/robot':>10}"
        )
        rows = []
        for n in args.sizes:
            r = bench(n, rule, args.seconds, args.seed)
            rows.append(r)
            print(
                f"{r['n']:>5} {r['targets']:>7} {r['side']:>7.1f} {r['steps']:>6} "
                f"{r['it_s']:>8.0f} {r['us_step']:>8.0f} {r['us_obs']:>8.0f} "
                f"{r['us_apply']:>8.0f} {r['us_robot']:>8.2f} {r['seen']:>10.1f}",
                flush=True,
            )
        first, last = rows[0], rows[-1]
        if len(rows) > 1:
            ratio = last["us_robot"] / first["us_robot"]
            print(
                f"cost per robot-step, N={last['n']} / N={first['n']}: {ratio:.2f} "
                f"(total cost ratio {last['us_step'] / first['us_step']:.1f}, "
                f"robot ratio {last['n'] / first['n']:.0f})"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
