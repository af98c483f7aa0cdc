"""Three hosts over a Fast DDS discovery server (issue 14): the world in one network namespace, agents in two.

scripts/netns-hosts puts the namespaces on one bridge (no multicast route:
simple discovery cannot cross it, the discovery server must); every process
runs through scripts/netns-exec (UDP only, so nothing takes the shared
memory shortcut between namespaces). The recipe is in docs/performance.md.
Skipped, with the reason, where the machine does not allow namespaces.
"""

from __future__ import annotations

import os
import shutil
import subprocess

import pytest

from ephem_analysis.bags import read_bag

from .helpers import DEMO, ROOT, inproc, module, start, stop

SCRIPTS = ROOT / "scripts"


@pytest.fixture
def three_hosts():
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root (CAP_NET_ADMIN, CAP_SYS_ADMIN)")
    if shutil.which("ip") is None and shutil.which("apt-get") is None:
        pytest.skip("no iproute2 (`ip`) and no apt-get to install it")
    tag = f"{os.getpid() % 100000}"
    names = [f"eph{tag}w", f"eph{tag}r", f"eph{tag}s"]
    net = f"10.232.{os.getpid() % 200 + 10}"
    up = subprocess.run([str(SCRIPTS / "netns-hosts"), net, *names], capture_output=True, text=True, timeout=300)
    if up.returncode != 0:
        subprocess.run([str(SCRIPTS / "netns-down"), *names], capture_output=True)
        pytest.skip(f"cannot create network namespaces here: {(up.stderr or up.stdout).strip()[-300:]}")
    try:
        yield net, names
    finally:
        subprocess.run([str(SCRIPTS / "netns-down"), *names], capture_output=True, timeout=60)


def on(host: str, server: str) -> list[str]:
    return ["env", f"ROS_DISCOVERY_SERVER={server}", str(SCRIPTS / "netns-exec"), host]


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_trial_across_three_hosts_over_a_discovery_server_equals_inproc(ros_domain, processes, tmp_path,
                                                                        three_hosts):
    net, (world_host, robots_a, robots_b) = three_hosts
    spec, rows, _ = inproc(DEMO, "demo")
    server_address = f"{net}.1:11811"
    server_program = str(ROOT / ".venv" / "bin" / "fast-discovery-server")
    if not os.path.exists(server_program):
        server_program = shutil.which("fast-discovery-server") or "fast-discovery-server"
    server = start(processes, ["ip", "netns", "exec", world_host, server_program, "-i", "0", "-l", f"{net}.1",
                               "-p", "11811"])
    server.wait_for("Server is running", 30)
    trial = ["--config", str(DEMO), "--condition", "demo"]
    bag = tmp_path / "bag"
    recorder = start(processes, on(world_host, server_address) + module("ephem_analysis.record_main", *trial,
                                                                         "--out", bag))
    recorder.wait_for("recorder ready", 60)
    agents = [start(processes, on(host, server_address) + module("ephem_agent.agents_main", *trial, "--robots",
                                                                 robots, "--wait-for-recorder"))
              for host, robots in ((robots_a, "0-4"), (robots_b, "5-9"))]
    world = start(processes, on(world_host, server_address) + module("ephem_world.world_main", *trial,
                                                                     "--wait-for-recorder"))
    world.finish("world", 200)
    for output, name in ((agents[0], "agents"), (agents[1], "agents"), (recorder, "recorder")):
        stop(output, name, codes=(0, 130, -2))  # they may be exiting by themselves already (trial over)
    stop(server, "discovery server", codes=(0, -2, 130, 1))
    assert "finished" in world.all()
    assert read_bag(bag).rows == rows
