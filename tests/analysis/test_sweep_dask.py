"""sweep --dask: trials on a Dask cluster give the local sweep's results (issue 18).

Every test runs the same 2 conditions x 2 trials on the demo arena and
compares the analysis CSVs with those of a local sweep: on a LocalCluster,
on a scheduler and two workers in three network namespaces that cannot see
the run folder (so the bags stream back), with a worker killed mid-trial,
and resumed after the client was interrupted.
"""

from __future__ import annotations

import io
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import pytest
from analysis_helpers import DEMO, child_env

from ephem_bringup import sweep
from ephem_bringup.sweep import run_sweep

ROOT = Path(__file__).resolve().parents[2]
ITERATIONS = 1500  # long enough (half a second a trial on a quiet machine) to kill a worker in the middle of one
# The timeouts below only guard against hangs: on a loaded 2-core machine one of these tests takes minutes.
TWO_BY_TWO = """\
extends: {demo}
trial: {{iterations: {iterations}, trials: 2}}
conditions:
  T1K: {{brain: {{memory_duration: 100}}}}
  NL:  {{brain: {{learning_mode: none}}}}
"""
TRIALS = [f"{c}/{c}_trial{t:02d}" for c in ("T1K", "NL") for t in (0, 1)]


def analysis_csvs(run_dir: Path) -> dict[str, str]:
    """Every CSV of the run's analysis, by path below analysis/, the run folder's path in them as RUN_DIR."""
    from ephem_analysis.analyze import analyze_run

    out = run_dir / "analysis"
    analyze_run(run_dir, out, quiet=True)
    csvs = {str(p.relative_to(out)): p.read_text(encoding="utf-8").replace(str(run_dir.resolve()), "RUN_DIR")
            for p in sorted(out.rglob("*.csv"))}
    assert csvs, f"no CSV in {out}"
    return csvs


def default_sigint() -> None:
    """In the child before exec: a test run in the background has SIGINT ignored, and children inherit that."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@contextmanager
def held(path: Path):
    """``EPHEM_SWEEP_HOLD=path`` in this process, whose LocalCluster's workers inherit it."""
    os.environ["EPHEM_SWEEP_HOLD"] = str(path)
    try:
        yield
    finally:
        del os.environ["EPHEM_SWEEP_HOLD"]


def finished(run_dir: Path) -> list[str]:
    return [t for t in TRIALS if (run_dir / t / "metadata.yaml").exists()]


@pytest.fixture(scope="module")
def two_by_two(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("dask_config") / "two_by_two.yaml"
    path.write_text(TWO_BY_TWO.format(demo=DEMO, iterations=ITERATIONS), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def local_csvs(tmp_path_factory, two_by_two) -> dict[str, str]:
    """The reference: the same sweep on the local pool, analysed."""
    run = tmp_path_factory.mktemp("local") / "run"
    outcomes = run_sweep(two_by_two, run, jobs=2, stream=io.StringIO())
    assert [o.ok for o in outcomes] == [True] * 4
    return analysis_csvs(run)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_local_cluster_equals_the_local_sweep(two_by_two, local_csvs, tmp_path, capsys):
    run = tmp_path / "run"
    assert sweep.main([str(two_by_two), "--out", str(run), "--dask", "local:2", "--no-analysis"]) == 0
    err = capsys.readouterr().err
    assert "running 4 on Dask (local:2)" in err and "2 worker(s)" in err
    assert err.count("written by") == 4 and "4/4 trials" in err  # the workers share RUN_DIR here
    assert analysis_csvs(run) == local_csvs
    assert not list(run.glob("*/.partial")) and not (run / ".sweep-share").exists()


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_worker_killed_mid_trial_the_sweep_still_equals_local(two_by_two, local_csvs, tmp_path):
    """SIGKILL the worker process writing a trial: Dask reruns the trial elsewhere, the half bag never counts."""
    run = tmp_path / "run"
    killed: list[tuple[Path, bool]] = []  # (the half bag, still there after the kill)
    done = threading.Event()
    # Every trial holds at its first report of steps while this file exists (dask_task.HOLD_ENV), so
    # the kill lands in the middle of a trial however fast the machine runs it.
    hold = tmp_path / "hold"
    hold.write_text("0")

    def kill_a_worker_mid_trial() -> None:
        while not done.is_set() and not killed:
            # An attempt writes RUN_DIR/<condition>/.partial/<host>-<pid>-<id>/<trial>/, a bag being written.
            for bag in run.glob("*/.partial/*-*-*/*/*.mcap"):
                pid = int(bag.parent.parent.name.split("-")[-2])
                os.kill(pid, signal.SIGKILL)
                killed.append((bag.parent, bag.parent.exists()))  # still there: it was not renamed into place
                hold.unlink()  # the others (and the rerun) go on
                return
            time.sleep(0.02)  # polling for the bag: its trial cannot end before the kill

    watcher = threading.Thread(target=kill_a_worker_mid_trial, daemon=True)
    watcher.start()
    try:
        with held(hold):
            outcomes = run_sweep(two_by_two, run, dask="local:2", stream=io.StringIO())
    finally:
        done.set()
        watcher.join(5)
    assert killed, "no trial was seen running"
    half_bag, left_behind = killed[0]
    assert left_behind, f"{half_bag} was renamed into place before the kill landed: not a mid-trial kill"
    assert sorted(o.name for o in outcomes) == sorted(t.split("/")[1] for t in TRIALS)
    assert all(o.ok for o in outcomes), [o.message for o in outcomes]
    assert finished(run) == TRIALS
    assert analysis_csvs(run) == local_csvs


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_resume_after_the_client_is_interrupted(two_by_two, local_csvs, tmp_path, processes):
    run = tmp_path / "run"
    log = (tmp_path / "client.log").open("w")
    # Once one trial is finished, every trial holds at its next report of steps (dask_task.HOLD_ENV):
    # at most the two running then (local:2) are done when the interrupt lands, however fast they run.
    hold = tmp_path / "hold"
    hold.write_text("1")
    client = processes([sys.executable, "-m", "ephem_bringup.sweep", str(two_by_two), "--out", str(run),
                        "--dask", "local:2", "--no-analysis"], stdout=log, stderr=subprocess.STDOUT,
                       env=dict(child_env(), EPHEM_SWEEP_HOLD=str(hold)), preexec_fn=default_sigint)
    deadline = time.monotonic() + 300  # a hang guard, not a race: the others wait for the interrupt
    while not finished(run) and client.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert finished(run), (tmp_path / "client.log").read_text()
    os.killpg(client.pid, signal.SIGINT)  # ^C: to the client and its LocalCluster alike
    assert client.wait(60) == 130, (tmp_path / "client.log").read_text()
    done_before = finished(run)
    assert 1 <= len(done_before) <= 2, (done_before, (tmp_path / "client.log").read_text())
    hold.unlink()
    out = io.StringIO()
    outcomes = run_sweep(two_by_two, run, dask="local:2", stream=out)
    assert sorted(o.name for o in outcomes) == sorted(t.split("/")[1] for t in TRIALS if t not in done_before)
    assert f"{len(done_before)} already done" in out.getvalue()
    assert analysis_csvs(run) == local_csvs


# --------------------------------------------------------------------------
# three hosts: the scheduler and the client on one, a worker on each of two others


@pytest.fixture
def lan():
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root (CAP_NET_ADMIN, CAP_SYS_ADMIN)")
    if shutil.which("ip") is None and shutil.which("apt-get") is None:
        pytest.skip("no iproute2 (`ip`) and no apt-get to install it")
    tag = f"{os.getpid() % 100000}"
    hosts = [f"ephd{tag}{h}" for h in "sab"]
    script = str(ROOT / "scripts" / "netns-lan")
    up = subprocess.run([script, "up", *hosts], capture_output=True, text=True, timeout=300)
    if up.returncode != 0:
        subprocess.run([script, "down", *hosts], capture_output=True)
        pytest.skip(f"cannot create network namespaces here: {(up.stderr or up.stdout).strip()[-300:]}")
    addresses = dict(line.split() for line in up.stdout.splitlines())
    try:
        yield [(host, addresses[host]) for host in hosts]
    finally:
        subprocess.run([script, "down", *hosts], capture_output=True, timeout=60)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_scheduler_and_two_workers_on_three_hosts_stream_the_bags_back(two_by_two, local_csvs, tmp_path,
                                                                       processes, lan):
    (scheduler_host, scheduler_ip), *workers = lan
    address = f"tcp://{scheduler_ip}:8786"
    dask_cli = str(Path(sys.executable).with_name("dask"))
    env = child_env()
    logs = tmp_path / "logs"
    logs.mkdir()

    def start(name: str, host: str, command: str) -> subprocess.Popen:
        out = (logs / f"{name}.log").open("w")
        return processes(["ip", "netns", "exec", host, "sh", "-c", command], stdout=out,
                         stderr=subprocess.STDOUT, env=env)

    start("scheduler", scheduler_host, f"exec '{dask_cli}' scheduler --host {scheduler_ip} --port 8786 "
          "--no-dashboard")
    for i, (host, ip) in enumerate(workers):
        # A host of its own: its own network, and no view of the run folder (a tmpfs over the test's
        # folder, in the mount namespace `ip netns exec` gives it), so it must stream the bags back.
        start(f"worker{i}", host, f"mount -t tmpfs none '{tmp_path}' && exec '{dask_cli}' worker {address} "
              f"--host {ip} --nthreads 1 --no-dashboard --death-timeout 60")
    run = tmp_path / "run"
    client_log = tmp_path / "client.log"
    with client_log.open("w") as out:
        client = subprocess.run(["ip", "netns", "exec", scheduler_host, sys.executable, "-m", "ephem_bringup.sweep",
                                 str(two_by_two), "--out", str(run), "--dask", address, "--no-analysis"],
                                stdout=out, stderr=subprocess.STDOUT, env=env, timeout=500)
    text = client_log.read_text()
    every_log = text + "".join(p.read_text() for p in logs.iterdir())
    assert client.returncode == 0, every_log
    assert text.count("streamed from") == 4, every_log
    assert finished(run) == TRIALS
    assert analysis_csvs(run) == local_csvs


def test_bad_dask_addresses_fail_clearly(two_by_two, tmp_path, capsys):
    for address, message in (("local:0", "local:N needs a number of workers N >= 1"),
                             ("my laptop", "give a scheduler address such as tcp://")):
        assert sweep.main([str(two_by_two), "--out", str(tmp_path / "r"), "--dask", address]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_a_worker_killed_while_the_local_cluster_starts_is_one_sweep_line(two_by_two, tmp_path, monkeypatch, capsys):
    """Issue 27, 9: a worker that dies while LocalCluster starts gave two tracebacks and no `sweep:` line."""
    from ephem_bringup.sweep import dask_runner

    (tmp_path / "killed_at_start.py").write_text("import os, signal\nos.kill(os.getpid(), signal.SIGKILL)\n")
    monkeypatch.setenv("PYTHONPATH", f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(dask_runner, "PRELOAD", ("killed_at_start",))
    code = sweep.main([str(two_by_two), "--out", str(tmp_path / "run"), "--dask", "local:1", "--no-analysis"])
    err = capsys.readouterr().err
    assert code != 0
    lines = [line for line in err.splitlines() if line.startswith("sweep:")]
    assert lines == ["sweep: --dask local:1: the local Dask cluster did not start (Nanny failed to start.)"], err
    assert "Traceback" not in err
