"""Floods and replays on /world/observations cost time, never the trial (issue 27, item 5).

Before, a keyless flood or replayed genuine batches pushed the world's batch out of the hosts'
16-sample readers: every robot went missing, and a host then refused every later batch as "stamped
ahead of the lockstep", so they never rejoined. Now the hosts' readers keep every sample
(``qos.OBSERVATIONS``), a replay is dropped from the step in its bytes before its code is checked,
and a batch that passed its code is the world's clock, so a process that missed batches rejoins.
"""

from __future__ import annotations

import json
import os
import signal
import sys
from collections import Counter
from pathlib import Path

import pytest

from ephem_agent.host_node import REPLAYED_BATCH
from ephem_analysis.bags import iter_messages, read_bag
from ephem_core.messages import ROBOT_MISSING, ROBOT_REJOINED
from ephem_core.trial_key import BAD_MAC, KEY_ENV, key_text, new_key

from .helpers import (DEMO, bag_messages, events_of, finish_trial, inproc, start, start_recorder, start_trial, stop,
                      without)

pytestmark = [pytest.mark.ros, pytest.mark.slow]

FLOOD = Path(__file__).resolve().parents[1] / "peers" / "observation_flood.py"
ITERATIONS = 300  # every step under the flood: hundreds of junk and replayed batches refused


def keyed(ros_domain) -> dict[str, str]:
    """The trial's environment with a trial key of its own (the flood holds none)."""
    return dict(ros_domain.env, **{KEY_ENV: key_text(new_key())})


def longest_absences(bag: Path) -> dict[int, int]:
    """Per robot, the most steps from a ROBOT_MISSING to the ROBOT_REJOINED that ended it."""
    since: dict[int, int] = {}
    longest: dict[int, int] = {}
    for _, _, event in iter_messages(bag, {"/world/events"}):
        if event.kind == ROBOT_MISSING:
            since.setdefault(event.robot, event.step)
        elif event.kind == ROBOT_REJOINED and event.robot in since:
            longest[event.robot] = max(longest.get(event.robot, 0), event.step - since.pop(event.robot))
    return longest


def flood_result(output) -> dict:
    line = next(line for line in stop(output, "flood").splitlines() if line.startswith("RESULT "))
    return json.loads(line.removeprefix("RESULT "))


@pytest.mark.timeout(240)
def test_a_junk_and_replay_flood_leaves_the_trial_equal_to_inproc(ros_domain, processes, tmp_path):
    spec, clean_rows, _ = inproc(DEMO, "demo", ITERATIONS)
    bag = tmp_path / "bag"
    # From the trial's first batch to its end: junk without a key, alternating with genuine batches replayed.
    keyless = {name: value for name, value in ros_domain.env.items() if name != KEY_ENV}
    flood = start(processes, [sys.executable, str(FLOOD), "--kind", "both", "--robots", str(len(spec.kinds)),
                              "--duration", "600", "--hosts", "2"], env=keyless)
    # The recorder last: the world steps only once it is ready, and it is started once the flood has matched
    # the world and the hosts, so the flood hears the first batch and floods every step, whatever the load.
    env = keyed(ros_domain)
    trial = start_trial(processes, DEMO, "demo", None, ["0-4", "5-9"], ITERATIONS, env=env,
                        world_extra=("--wait-for-recorder",), agents_extra=("--wait-for-recorder",))
    flood.wait_for("flood matched", 120)
    trial.recorder = start_recorder(processes, DEMO, "demo", bag, ITERATIONS, env=env)
    flood.wait_for("flood started", 120)
    trial.world.finish("world", 200)
    sent = flood_result(flood)
    finish_trial(trial, 10)
    world = trial.world.all()
    assert "treated as idle" not in world, world  # no robot went missing: every genuine batch got through
    assert f"finished {ITERATIONS} iterations" in world
    result = read_bag(bag)
    assert result.complete, result.verdict
    assert without(result.rows) == without(clean_rows)
    reasons = " | ".join(result.verdict.reasons)
    assert result.verdict.status == "perturbed", reasons
    assert "a publisher of an unexpected node on /world/observations" in reasons, reasons
    refused = Counter()
    for state in events_of(bag_messages(bag), "reject"):
        refused[state.reason] += 1
    # Both kinds were refused, each for its own reason: replays from their step, junk by its code.
    assert refused[REPLAYED_BATCH] > 0, refused
    assert refused[BAD_MAC] > 0, refused
    assert sent["sent"]["junk"] > 0, sent
    assert sent["sent"]["replay"] > 0, sent
    print(f"\nOBSERVATION FLOOD: {sent}; reject states by reason {dict(refused)}")


@pytest.mark.timeout(240)
def test_a_process_that_missed_batches_rejoins_at_the_next_one(ros_domain, processes, tmp_path):
    """The world's writer keeps its last 256 batches: a process stopped for longer misses some, then
    rejoins at the first it takes (its code makes it the world's), where it refused every later one."""
    bag = tmp_path / "bag"
    trial = start_trial(processes, DEMO, "demo", bag, ["0-4", "5-9"], 2500,
                        world_extra=("--command-timeout", "0.005"), env=keyed(ros_domain))
    trial.world.wait_for("progress 1000/", 120)
    stopped = trial.agents[1].process.pid
    os.kill(stopped, signal.SIGSTOP)
    try:  # the world goes on without robots 5-9, one short timeout per step, far past its writer's history
        trial.world.wait_for("progress 2000/", 120)
    finally:
        os.kill(stopped, signal.SIGCONT)
    finish_trial(trial, 120)
    assert "robot_5 rejoined" in trial.world.all()
    longest = longest_absences(bag)
    # Missing for longer than the world's writer keeps batches, and back: it took a batch past a gap.
    assert all(longest.get(i, 0) > 256 for i in range(5, 10)), longest
    agents = trial.agents[1].all()
    assert "stamped ahead" not in agents, agents
    result = read_bag(bag)
    assert not result.clean, result.verdict
