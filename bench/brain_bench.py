"""Microseconds per ``Brain.step`` for an I robot and an M robot (no ROS, no world).

Each scenario steps one brain with a fixed, typical observation (only the
step number advances) and an empty inbox, unless the scenario says
otherwise. Timings are medians over batches of ``--batch`` steps after a
warm-up, taken in ``--rounds`` rounds of which the quietest counts, so other
processes on the machine disturb them little; the spread column is the
10th-90th percentile of all batches. The last column is the same step with
py_trees' own tick (``Brain.py_trees_tick = True``) instead of fast_tick.

Scenarios:

* nothing seen: the robot walks (two other robots in sight, not too close);
* target seen: three targets in sight. For the I robot the colour is
  unknown, so it asks once and then walks while the query is open (re-asked
  every ``query_timeout``); for the M robot it approaches a red target (its
  first handler) or a blue one (its last);
* carrying: on the way to the zone;
* avoid: another robot too close;
* I robot, learned R: after a graft, the same observations as the M robot;
* answer a query / graft a response: one knowledge message in the inbox
  (the graft builds, sets up and inserts a 5-behaviour subtree; it is timed
  on fresh brains, once each).

Run: ``PYTHONPATH=src/ephem_agent python bench/brain_bench.py``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

_ROOT = Path(__file__).resolve().parents[1]
_path = str(_ROOT / "src" / "ephem_agent")
if _path not in sys.path:
    sys.path.insert(0, _path)

from ephem_core.arena import ArenaGeometry  # noqa: E402
from ephem_agent.brain import Brain  # noqa: E402
from ephem_core.config.brain import BrainConfig  # noqa: E402
from ephem_core.messages import (  # noqa: E402
    BLUE,
    GREEN,
    NO_COLOUR,
    NO_TARGET,
    RED,
    YELLOW,
    KnowledgeQuery,
    KnowledgeResponse,
    Observation,
)

ARENA = ArenaGeometry(20.0, 20.0, 2.0)
CONFIG = BrainConfig()
REACH = 0.3
OTHERS = [13.0, 12.0, 6.0, 7.5]  # two robots in sight, nearest first, not too close


def obs(step=0, *, x=10.0, y=10.0, theta=0.3, targets=(), carrying=NO_TARGET, colour=NO_COLOUR, robots=OTHERS):
    return Observation(
        step=step, knowledge_expected=0, x=x, y=y, theta=theta, carrying=carrying, carrying_colour=colour,
        target_ids=[t[0] for t in targets], target_colours=[t[1] for t in targets],
        target_xy=[v for t in targets for v in t[2:]], robot_xy=list(robots),
    )


def seen(first):
    """Three targets in sight, the first of colour ``first`` (nearest first)."""
    others = [c for c in (GREEN, YELLOW, BLUE, RED) if c != first][:2]
    return [(11, first, 12.0, 11.0), (12, others[0], 14.0, 13.0), (13, others[1], 6.0, 15.0)]


_names = iter(range(10**9))


def new_brain(kind: str) -> Brain:
    return Brain(f"robot_{next(_names)}", kind, CONFIG, ARENA, 7, REACH)


def learned_i_robot() -> Brain:
    brain = new_brain("I")
    _, outbox, _ = brain.step(obs(0, targets=seen(RED)), [])
    query = outbox[0]
    response = KnowledgeResponse(1, 1, query.query_id, "robot_x", brain.name, 10.0, 10.0, RED,
                                 new_brain("M").strings[RED])
    brain.step(obs(1), [response])
    assert RED in brain.known
    return brain


def time_steps(brain: Brain, observation: Observation, steps: int, batch: int, inbox=None) -> list[float]:
    """Per-step µs of each batch, stepping from the brain's next step on."""
    start = observation.step + 10  # leave the setup steps behind
    per_batch = []
    k = start
    for _ in range(200):  # warm-up
        observation.step = k
        brain.step(observation, inbox() if inbox else [])
        k += 1
    for _ in range(steps // batch):
        if inbox is None:
            t0 = time.perf_counter_ns()
            for _ in range(batch):
                observation.step = k
                brain.step(observation, [])
                k += 1
            elapsed = time.perf_counter_ns() - t0
        else:
            messages = [inbox() for _ in range(batch)]
            t0 = time.perf_counter_ns()
            for message in messages:
                observation.step = k
                brain.step(observation, message)
                k += 1
            elapsed = time.perf_counter_ns() - t0
        per_batch.append(elapsed / batch / 1000.0)
    return per_batch


def time_grafts(count: int) -> list[float]:
    """µs of the step that grafts a response, each on a fresh I robot with an open query."""
    text = new_brain("M").strings[BLUE]
    samples = []
    for _ in range(count):
        brain = new_brain("I")
        _, outbox, _ = brain.step(obs(0, targets=seen(BLUE)), [])
        response = KnowledgeResponse(1, 1, outbox[0].query_id, "robot_x", brain.name, 10.0, 10.0, BLUE, text)
        observation = obs(1)
        t0 = time.perf_counter_ns()
        brain.step(observation, [response])
        samples.append((time.perf_counter_ns() - t0) / 1000.0)
        assert BLUE in brain.known
        brain.close()
    return samples


def scenarios():
    """(robot, scenario, brain factory, observation, inbox factory or None)."""
    query_seq = iter(range(1, 10**9))

    def a_query():
        n = next(query_seq)
        return [KnowledgeQuery(0, n, n, "robot_asker", 11.0, 10.0, GREEN)]

    zone_dir = -2.36  # roughly towards the red zone from (10, 10)
    return [
        ("I", "nothing seen (walk)", lambda: new_brain("I"), obs(), None),
        ("I", "target seen (asks, then walks)", lambda: new_brain("I"), obs(targets=seen(RED)), None),
        ("I", "avoid (robot too close)", lambda: new_brain("I"), obs(robots=[10.2, 10.1]), None),
        ("I+R", "learned R: nothing seen", learned_i_robot, obs(), None),
        ("I+R", "learned R: red target seen", learned_i_robot, obs(targets=seen(RED)), None),
        ("I+R", "learned R: carrying red", learned_i_robot, obs(carrying=11, colour=RED, theta=zone_dir), None),
        ("M", "nothing seen (walk)", lambda: new_brain("M"), obs(), None),
        ("M", "red target seen (1st handler)", lambda: new_brain("M"), obs(targets=seen(RED)), None),
        ("M", "blue target seen (4th handler)", lambda: new_brain("M"), obs(targets=seen(BLUE)), None),
        ("M", "carrying red", lambda: new_brain("M"), obs(carrying=11, colour=RED, theta=zone_dir), None),
        ("M", "carrying blue", lambda: new_brain("M"), obs(carrying=11, colour=BLUE, x=5.0, y=15.0), None),
        ("M", "avoid (robot too close)", lambda: new_brain("M"), obs(robots=[10.2, 10.1]), None),
        ("M", "answers a query (1 in inbox)", lambda: new_brain("M"), obs(), a_query),
    ]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20000, help="timed steps per scenario (default 20000)")
    parser.add_argument("--batch", type=int, default=100, help="steps per timed batch (default 100)")
    parser.add_argument("--grafts", type=int, default=300, help="fresh brains for the graft timing (default 300)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds per scenario; the quietest counts (default 3)")
    args = parser.parse_args(argv)
    if args.batch < 1 or args.rounds < 1 or args.steps < args.batch * args.rounds * 4 or args.grafts < 10:
        parser.error("need --batch >= 1, --rounds >= 1, --steps >= 4 * --batch * --rounds and --grafts >= 10")

    from importlib.metadata import version

    print(f"ephem brain bench: py_trees {version('py_trees')}, Python {sys.version.split()[0]}, "
          f"{args.steps} steps per scenario in batches of {args.batch}")
    print()
    has_switch = hasattr(new_brain("I"), "py_trees_tick")
    print(f"| {'robot':5} | {'scenario':34} | {'µs/step':>16} | {'p10-p90':>13} | {'py_trees tick':>13} |")
    print(f"|{'-' * 7}|{'-' * 36}|{'-' * 18}|{'-' * 15}|{'-' * 15}|")
    for robot, scenario, factory, (observation, inbox) in ((r, s, f, (o, i)) for r, s, f, o, i in scenarios()):
        brain = factory()
        rounds = [time_steps(brain, observation, args.steps // args.rounds, args.batch, inbox) for _ in range(args.rounds)]
        batches = sorted(b for r in rounds for b in r)
        best = min(statistics.median(r) for r in rounds)  # the quietest round: robust to other load
        p10, p90 = batches[len(batches) // 10], batches[(len(batches) * 9) // 10 - 1]
        slow = "n/a"
        if has_switch:  # the same scenario ticked by py_trees' own generators, for comparison
            reference = factory()
            reference.py_trees_tick = True
            slow = min(statistics.median(time_steps(reference, observation, args.steps // (4 * args.rounds), args.batch, inbox))
                       for _ in range(args.rounds))
            slow = f"{slow:.1f}"
            reference.close()
        print(f"| {robot:5} | {scenario:34} | {best:16.1f} | {p10:6.1f}-{p90:<6.1f} | {slow:>13} |")
        brain.close()
    grafts = sorted(time_grafts(args.grafts))
    p10, p90 = grafts[len(grafts) // 10], grafts[(len(grafts) * 9) // 10 - 1]
    print(f"| {'I':5} | {'grafts a response (one-off)':34} | {statistics.median(grafts):16.1f} | {p10:6.1f}-{p90:<6.1f} | {'':>13} |")
    print()
    print("µs/step: median over batches of the quietest of --rounds rounds; p10-p90: over all batches.")
    print("I+R: an I robot after grafting the red subtree. Steps include the memory-manager check.")
    print("py_trees tick: the same step with Brain.py_trees_tick = True (py_trees' generators, not fast_tick).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
