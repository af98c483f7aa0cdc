"""Dead and restarted robots (issue 8): kill an agents process mid-trial, restart it, the robots rejoin."""

from __future__ import annotations

import os
import re
import signal
import time

import pytest

from ephem_core.messages import ROBOT_MISSING, ROBOT_REJOINED
from ephem_agent.trees import innate_colours
from ephem_analysis.bags import iter_messages, read_bag

from .helpers import DEMO, events_of, bag_messages, finish_trial, module, start, start_trial, stop, trial_args

# Long enough that the restarted process (a Python start, DDS discovery: seconds) rejoins
# before the end even on a fast machine: 9000 steps after the kill.
ITERATIONS = 10000


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_killed_agents_process_rejoins_after_restart(ros_domain, processes, tmp_path):
    bag = tmp_path / "bag"
    trial = start_trial(processes, DEMO, "demo", bag, ["0-4", "5-9"], iterations=ITERATIONS,
                        world_extra=("--command-timeout", "2"))  # 0.5 s: live robots missed it under load
    try:
        trial.world.wait_for("progress 1000/", 90)
    except AssertionError as error:  # a start-up that did not connect: what each agents process waited for
        raise AssertionError("\n".join([str(error), *(agents.all() for agents in trial.agents)])) from None
    os.killpg(trial.agents[1].process.pid, signal.SIGKILL)
    trial.world.wait_for("robot_9 sent no command", 30)
    killed_at = time.monotonic()
    # While the new process starts (a Python start and discovery: seconds), the world steps on with robots 5-9 idle.
    restarted = start(processes, module("ephem_agent.agents_main", *trial_args(DEMO, "demo", ITERATIONS),
                                        "--robots", "5-9", "--wait-for-recorder", "--barrier-timeout", "1"))
    trial.world.wait_for("rejoined", 60)
    rejoin_delay = time.monotonic() - killed_at
    trial.agents[1] = restarted
    finish_trial(trial, 150)
    log = trial.world.all()

    events = [m for _, _, m in iter_messages(bag, {"/world/events"})]
    # A live process that stalls past the command timeout (seen under load: 2-2.5 s) is declared missing too,
    # and rejoins: what this test is about are the killed robots, missing from the kill's step on.
    kill_step = min(m.step for m in events if m.kind == ROBOT_MISSING and m.robot == 9 and m.step >= 1000)
    missing: dict[int, int] = {}
    for m in events:
        if m.kind == ROBOT_MISSING and m.step >= kill_step:
            missing.setdefault(m.robot, m.step)
    rejoined: dict[int, int] = {}
    for m in events:
        if m.kind == ROBOT_REJOINED and m.robot in missing and m.step > missing[m.robot]:
            rejoined.setdefault(m.robot, m.step)
    # The world logged the dead robots, treated them as idle and kept stepping to the end.
    assert {5, 6, 7, 8, 9} <= set(missing), events
    assert all(f"robot_{i} sent no command for step" in log for i in range(5, 10))
    steps = [step for _, _, step in iter_messages(bag, {"/clock"})]
    assert steps == list(range(ITERATIONS))
    assert read_bag(bag).complete
    # The recorder says when it lost (or matched again) a writer mid-trial: what it publishes unmatched is lost.
    # (Lost once the killed participant's lease runs out; matched again once the restarted one is found.)
    assert re.search(r"(lost the match of|matched) [0-9]+ knowledge state writer\(s\) at step", trial.recorder.all()
                     ), trial.recorder.all()
    # Restarted with the same names, they rejoined, after they went missing, and stayed.
    assert {5, 6, 7, 8, 9} <= set(rejoined), events
    assert all(rejoined[i] > missing[i] for i in range(5, 10))
    last = {}
    for m in events:
        if m.kind in (ROBOT_MISSING, ROBOT_REJOINED):
            last[m.robot] = m.kind
    assert all(last.get(i, ROBOT_REJOINED) == ROBOT_REJOINED for i in range(10)), last  # all back at the end
    # Each restarted robot began again with its innate knowledge only ("spawn" after the restart).
    spawns = {}
    for m in events_of(bag_messages(bag), "spawn"):
        spawns.setdefault(m.robot, []).append(m)
    kinds = read_bag(bag).spec["kinds"]
    for i in range(5, 10):
        first, again = spawns[f"robot_{i}"]
        assert first.step == 0
        assert again.step >= missing[i]
        assert again.innate_mask == sum(1 << c for c in innate_colours(kinds[i]))
        assert again.learned_mask == 0
        assert list(again.learned_at) == [-1, -1, -1, -1]
    for i in range(5):
        assert len(spawns[f"robot_{i}"]) == 1
    print(f"\nDEAD: robots 5-9 missing at step {min(missing.values())}, restarted process rejoined at steps "
          f"{sorted(rejoined.values())} ({rejoin_delay:.1f} s after the kill was noticed); "
          f"{len(steps)} steps recorded")


def test_restarted_robot_stops_cleanly(ros_domain, processes, tmp_path):
    """An agents process with no world to talk to waits, and exits 130 on SIGINT (no trial ended: no success)."""
    agents = start(processes, module("ephem_agent.agents_main", *trial_args(DEMO, "demo"), "--robots", "0-1"))
    agents.wait_for("starting robots", 60)  # its nodes exist, and it spins, waiting for a world
    text = stop(agents, "agents", 20, codes=(130,))
    assert "Traceback" not in text
    assert "before the end of the trial" in text
