"""How swarm looks after its children (issue 12, bugs 4 and 5) and the one ROS_DOMAIN_ID rule (bug 6).

No DDS here: the children are plain Python processes standing in for the
world and the agents.
"""

from __future__ import annotations

import contextlib
import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

from ephem_bringup import swarm
from ephem_bringup.sweep import jobs as sweep_jobs
from ephem_core import domain_ids
from ephem_core.cli import TEARDOWN_HUNG
from ephem_core.errors import ConfigError
from entry_points import run_entry_point

ROOT = Path(__file__).resolve().parents[2]
THREE = str(ROOT / "tests" / "data" / "three_robots.yaml")


def open_paths() -> set[str]:
    fds = Path("/proc/self/fd")
    paths = set()
    for fd in fds.iterdir():
        with contextlib.suppress(OSError):
            paths.add(os.readlink(fd))
    return paths


@pytest.mark.subprocess
@pytest.mark.skipif(not Path("/proc/self/fd").is_dir(), reason="needs /proc (Linux)")
def test_swarm_keeps_no_log_file_open(tmp_path):
    processes = swarm.Processes()
    log = tmp_path / "agents0.log"
    proc = processes.start("agents0", ["json.tool", "--help"], dict(os.environ), log)
    assert str(log) not in open_paths()  # the child holds it, we do not
    assert proc.wait(timeout=60) == 0
    assert "usage" in log.read_text()


@pytest.mark.subprocess
def test_a_dead_agents_process_stops_the_world_without_waiting_for_its_output(tmp_path):
    processes = swarm.Processes()
    # A world that says nothing for a minute (as one waiting for its robots does)...
    # (SIGINT's default handler set explicitly, as the entry points do (ephem_core.ros.spin): a child
    # inherits an ignored SIGINT from a shell's background job, and would then sleep on.)
    world = processes.start_piped("world", ["timeit", "-n", "1", "-r", "1", "-s",
                                            "import signal; signal.signal(signal.SIGINT, signal.default_int_handler)",
                                            "import time; time.sleep(60)"], dict(os.environ))
    # ...and an agents process that dies at start-up (json.tool on a missing file exits 2).
    processes.start("agents0", ["json.tool", str(tmp_path / "missing.json")], dict(os.environ),
                    tmp_path / "agents0.log")
    swarm.relay(world, processes, tmp_path / "world.log", "t", quiet=True)
    # relay returns only once the world has exited: it was stopped by us,
    # not by the end of its minute (which would exit 0 and leave it unsignalled).
    assert processes.signalled == {"world"}
    assert world.returncode != 0
    assert "agents0 exited with 2" in processes.failures()


@pytest.mark.subprocess
def test_a_child_that_leaves_before_the_world_finished_stops_the_world(tmp_path, capsys):
    """Issue 27, 3: an agents process that exits 0 (it took a forged end) while the world runs."""
    processes = swarm.Processes()
    world = processes.start_piped("world", ["timeit", "-n", "1", "-r", "1", "-s",
                                            "import signal; signal.signal(signal.SIGINT, signal.default_int_handler)",
                                            "import time; time.sleep(60)"], dict(os.environ))
    processes.start("agents0", ["json.tool", "--help"], dict(os.environ), tmp_path / "agents0.log")  # exits 0
    swarm.relay(world, processes, tmp_path / "world.log", "t", quiet=True)
    assert processes.signalled == {"world"}
    assert "t: agents0 left before the world finished the trial" in capsys.readouterr().err


@pytest.mark.subprocess
def test_children_that_leave_after_the_world_finished_are_not_dead():
    processes = swarm.Processes()
    processes.procs["agents0"] = subprocess.Popen([sys.executable, "-c", "pass"])
    processes.procs["agents0"].wait()
    assert processes.dead_helper("world", main_finished=True) is None
    assert processes.dead_helper("world", main_finished=False) == "agents0"


@pytest.mark.subprocess
def test_a_child_whose_watchdog_ended_its_hung_teardown_after_the_trial_is_named_not_failed(tmp_path, capsys):
    """ephem_core.ros.spin: SIGALRM ends a teardown hung in Fast DDS (cli.TEARDOWN_HUNG)."""
    processes = swarm.Processes()
    for name in ("world", "agents0", "recorder"):
        processes.procs[name] = subprocess.Popen([sys.executable, "-c", "import os, signal; "
                                                  "os.kill(os.getpid(), signal.SIGALRM)"])
        assert processes.procs[name].wait(timeout=60) == TEARDOWN_HUNG
    assert processes.dead_helper("world", main_finished=True) is None  # its part was done
    assert swarm.stop_all(processes, 3, interrupted=False, world_finished=True)
    assert processes.failures(finished=True) == []
    assert sorted(processes.hung_in_teardown()) == ["agents0", "recorder", "world"]
    # Before the world said it finished, the same exit is a failure, and the trial did not finish.
    assert not swarm.stop_all(processes, 3, interrupted=False, world_finished=False)
    assert processes.failures(finished=False) == [f"{name} exited with {TEARDOWN_HUNG}"
                                                  for name in ("world", "agents0", "recorder")]


def test_domain_id_rule_is_one_range():
    assert (domain_ids.LOWEST, domain_ids.HIGHEST) == (0, 101)
    assert domain_ids.check_domain_id(101) == 101
    for bad in (-1, 102, 232):
        with pytest.raises(ConfigError, match=r"--domain-id: must be in 0\.\.101"):
            domain_ids.check_domain_id(bad)
    assert sweep_jobs.MAX_DOMAIN == domain_ids.HIGHEST
    assert domain_ids.domain_id_from_env({}) == 0
    assert domain_ids.domain_id_from_env({"ROS_DOMAIN_ID": " 7 "}) == 7
    with pytest.raises(ConfigError, match="ROS_DOMAIN_ID: not an integer"):
        domain_ids.domain_id_from_env({"ROS_DOMAIN_ID": "seven"})
    with pytest.raises(ConfigError, match="ROS_DOMAIN_ID: must be in"):
        domain_ids.domain_id_from_env({"ROS_DOMAIN_ID": "150"})


@pytest.mark.parametrize(("args", "env", "needle"), [
    (["--domain-id", "150"], {}, "--domain-id: must be in 0..101"),
    ([], {"ROS_DOMAIN_ID": "200"}, "ROS_DOMAIN_ID: must be in 0..101"),
])
def test_swarm_refuses_a_domain_outside_the_rule(tmp_path, args, env, needle, monkeypatch):
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    out = run_entry_point("ephem_bringup.swarm", ["--config", THREE, "--out", tmp_path / "out", *args])  # main(argv)
    assert out.returncode == 2, out.stderr
    assert out.stderr.startswith("swarm: ")
    assert needle in out.stderr
    assert "Traceback" not in out.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.subprocess
def test_demo_picks_a_private_domain_no_test_holds():
    assert "python -m ephem_core.domain_ids" in (ROOT / "scripts" / "demo").read_text()
    held = {}
    try:
        for domain in range(domain_ids.PRIVATE_FIRST, domain_ids.HIGHEST + 1):
            fd = domain_ids.try_lock(domain)
            if fd is not None:
                held[domain] = fd
        if not held:
            pytest.skip("every private domain is held by other test processes")
        keep = max(held)
        os.close(held.pop(keep))  # the one id nobody holds now
        picked = domain_ids.pick_free(random.Random(1))
        out = subprocess.run([sys.executable, "-m", "ephem_core.domain_ids"], capture_output=True, text=True,
                             timeout=60, check=True)
        if (picked, out.stdout.strip()) != (keep, str(keep)):
            probe = domain_ids.try_lock(keep)
            if probe is None:
                pytest.skip(f"another process took domain {keep} meanwhile")
            os.close(probe)
            # Every id free at the start is held here but keep: another id was held by another process
            # then (a DDS test on another pytest-xdist worker) and left since, which is no wrong pick.
            chosen = {picked, int(out.stdout.strip())} - {keep}
            if not chosen & set(held):
                pytest.skip(f"another process left domain {sorted(chosen)} meanwhile")
        assert (picked, out.stdout.strip()) == (keep, str(keep))
    finally:
        for fd in held.values():
            os.close(fd)


def test_the_barrier_timeout_follows_the_command_timeout_and_swarm_forwards_it(tmp_path, monkeypatch):
    """Issue 24, defect 1: the barrier gave up after 10 s, as the world did: it could never fire first."""
    from ephem_core import cli

    assert cli.BARRIER_TIMEOUT < cli.COMMAND_TIMEOUT
    assert cli.barrier_timeout(120.0) == 60.0
    with pytest.raises(ConfigError, match="must be below --command-timeout"):
        cli.check_barrier_timeout(10.0, 10.0)
    with pytest.raises(ConfigError, match="must be below --command-timeout"):
        swarm.main(["--config", THREE, "--command-timeout", "5", "--barrier-timeout", "6", "--out", str(tmp_path)])
    started: dict[str, list[str]] = {}

    class Stop(Exception):
        pass

    def start(self, name, args, env, log):
        started[name] = args
        if name.startswith("agents"):
            raise Stop

    monkeypatch.setattr(swarm.Processes, "start", start)
    for given, forwarded in ((None, "60.0"), (7.5, "7.5")):
        with pytest.raises(Stop):
            swarm.run_trial_ros(THREE, "in_range", 0, None, 77, command_timeout=120.0, log_dir=tmp_path,
                                barrier_timeout=given)
        agents = started["agents0"]
        assert agents[agents.index("--barrier-timeout") + 1] == forwarded


@pytest.mark.subprocess
def test_children_forked_by_a_thread_that_ends_live_on(tmp_path):
    """Issue 24, defect 2: PR_SET_PDEATHSIG fires when the forking *thread* exits (a Dask task's)."""
    import threading

    from ephem_bringup import spawn

    if spawn._STOP_WITH_PARENT is None or not Path("/proc/self/task").is_dir():
        pytest.skip("no prctl or /proc (not Linux)")
    # The child says when it is ready, reports any SIGINT, and exits at the end of its stdin.
    code = ("import signal, sys\n"
            "signal.signal(signal.SIGINT, lambda *a: print('SIGINT', flush=True))\n"
            "print('ready', flush=True)\n"
            "sys.stdin.read()\n")
    out: list[subprocess.Popen] = []
    thread = threading.Thread(target=lambda: out.append(spawn.popen(
        [sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)))
    thread.start()
    thread.join()
    [child] = out
    assert child.stdout.readline() == "ready\n"
    # The kernel sends the parent-death signal as the forking thread exits, before its task leaves /proc.
    while (Path("/proc/self/task") / str(thread.native_id)).exists():
        threading.Event().wait(0.01)
    rest, _ = child.communicate("", timeout=60)  # a signal already sent is handled before the end of stdin
    assert rest == ""
    assert child.returncode == 0
