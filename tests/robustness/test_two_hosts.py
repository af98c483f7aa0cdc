"""Two hosts (issue 8): world and recorder in one network namespace, the agents in another.

The namespaces are joined by a veth pair (scripts/netns-up); every process
runs through scripts/netns-exec (DDS discovery over the subnet, UDP only).
Skipped, with the reason, where the machine does not allow namespaces.
"""

from __future__ import annotations

import subprocess
import time

import pytest

from ephem_core.messages import ROBOT_MISSING, ROBOT_REJOINED
from ephem_analysis.bags import iter_messages, read_bag

from .helpers import DEMO, SCRIPTS, finish_trial, inproc, on, start_trial



def link(host: str, state: str) -> None:
    subprocess.run([str(SCRIPTS / "netns-link"), host, state], check=True, timeout=30)


@pytest.mark.slow
@pytest.mark.timeout(150)
def test_trial_across_two_hosts_equals_inproc(ros_domain, processes, tmp_path, hosts):
    world_host, robot_host = hosts
    spec, rows, _ = inproc(DEMO, "demo")
    bag = tmp_path / "bag"
    trial = start_trial(processes, DEMO, "demo", bag, ["0-4", "5-9"], prefix=on(robot_host),
                        world_prefix=on(world_host))
    finish_trial(trial, 120)
    assert read_bag(bag).rows == rows


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_cut_cable_robots_missing_then_rejoin(ros_domain, processes, tmp_path, hosts):
    world_host, robot_host = hosts
    iterations = 4000
    bag = tmp_path / "bag"
    trial = start_trial(processes, DEMO, "demo", bag, ["0-4", "5-9"], iterations=iterations,
                        world_extra=("--command-timeout", "0.5"), prefix=on(robot_host), world_prefix=on(world_host))
    trial.world.wait_for("progress 1000/", 90)
    link(robot_host, "down")
    cut = time.monotonic()
    try:
        trial.world.wait_for("sent no command", 30)
        time.sleep(3.0)  # the world steps on, every robot idle
    finally:
        link(robot_host, "up")
    down = time.monotonic() - cut
    trial.world.wait_for("rejoined", 60)
    finish_trial(trial, 150)

    events = [m for _, _, m in iter_messages(bag, {"/world/events"})]
    missing = {m.robot: m.step for m in events if m.kind == ROBOT_MISSING}
    rejoined = {m.robot: m.step for m in events if m.kind == ROBOT_REJOINED}
    assert sorted(missing) == list(range(10)), events
    assert sorted(rejoined) == list(range(10)), events
    assert all(rejoined[i] > missing[i] for i in range(10))
    # The world kept stepping while the cable was down, and stepped to the end.
    steps = [step for _, _, step in iter_messages(bag, {"/clock"})]
    assert steps == list(range(iterations))
    stepped_while_down = min(rejoined.values()) - max(missing.values())
    assert stepped_while_down >= 2
    last = {}
    for m in events:
        if m.kind in (ROBOT_MISSING, ROBOT_REJOINED):
            last[m.robot] = m.kind
    assert all(kind == ROBOT_REJOINED for kind in last.values()), last
    print(f"\nTWO HOSTS: cable down {down:.1f} s: robots missing from step {min(missing.values())}, world "
          f"stepped {stepped_while_down} steps with all robots idle, all rejoined by step "
          f"{max(rejoined.values())}; trial finished ({len(steps)} steps)")
