"""Helpers of the robustness tests: start a trial's processes, read bags, compare with inproc."""

from __future__ import annotations

import contextlib
import os
import queue
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
THREE = ROOT / "tests" / "data" / "three_robots.yaml"
DEMO = ROOT / "config" / "demo.yaml"
ROGUE = ROOT / "tests" / "peers" / "rogue_peer.py"
SCRIPTS = ROOT / "scripts"

# Columns that a rogue's traffic changes by design: messages claiming a
# robot's name are counted from the topics, and every refusal is a rejection.
TRAFFIC_COLUMNS = ("queries_sent", "responses_sent", "rejected")


def module(name: str, *args: Any) -> list[str]:
    return [sys.executable, "-m", name, *map(str, args)]


def trial_args(config: Path | str, condition: str, iterations: int | None = None) -> list[str]:
    args = ["--config", str(config), "--condition", condition]
    if iterations is not None:
        args += ["--iterations", str(iterations)]
    return args


class Output:
    """Reads a process's stdout and stderr on threads, so it never blocks on a full pipe."""

    def __init__(self, process: subprocess.Popen):
        self.process = process
        self.lines: queue.Queue[tuple[str, str]] = queue.Queue()
        self.text = {"stdout": [], "stderr": []}
        self.threads = [threading.Thread(target=self._pump, args=(name,), daemon=True)
                        for name in ("stdout", "stderr") if getattr(process, name) is not None]
        for thread in self.threads:
            thread.start()

    def _pump(self, name: str) -> None:
        for line in getattr(self.process, name):
            self.text[name].append(line)
            self.lines.put((name, line))

    def wait_for(self, needle: str, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                _, line = self.lines.get(timeout=0.1)
            except queue.Empty:
                if self.process.poll() is not None and all(not t.is_alive() for t in self.threads):
                    break
                continue
            if needle in line:
                return line
        raise AssertionError(f"no line with {needle!r} within {timeout} s; output:\n{self.all()}")

    def all(self) -> str:
        return "".join(self.text["stdout"]) + "".join(self.text["stderr"])

    def finish(self, name: str, timeout: float, codes: tuple[int, ...] = (0,)) -> str:
        try:
            self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
            raise AssertionError(f"{name} did not finish within {timeout} s\n{self.all()}") from None
        for thread in self.threads:
            thread.join(5)
        assert self.process.returncode in codes, f"{name} exited {self.process.returncode}\n{self.all()}"
        return self.all()


def start(processes, args: list[str], **kwargs) -> Output:
    return Output(processes(args, **kwargs))


@dataclass
class Trial:
    """The processes of one ROS trial started by hand (the way swarm starts them)."""

    recorder: Output | None = None
    agents: list[Output] = field(default_factory=list)
    world: Output | None = None
    rogue: Output | None = None  # the agents process that carries the rogue (start_trial's ``rogue``)


def start_recorder(processes, config, condition, bag: Path, iterations: int | None = None, prefix: tuple | list = (),
                   env: dict | None = None) -> Output:
    """The trial's recorder, writing ``bag`` (``start_trial`` starts it first, and waits for it)."""
    command = list(prefix) + module("ephem_analysis.record_main", *trial_args(config, condition, iterations), "--out", bag)
    return start(processes, command, **({"env": env} if env is not None else {}))


def start_trial(processes, config, condition, bag: Path | None, robot_groups: list[str],
                iterations: int | None = None, world_extra: tuple = (), agents_extra: tuple = (),
                prefix: tuple = (), world_prefix: tuple | None = None, env: dict | None = None,
                rogue: tuple[str, list[str]] | None = None) -> Trial:
    """Recorder (if ``bag``), one agents process per robot group, then the world.

    ``prefix`` is put before every command (e.g. ``ip netns exec ns``),
    ``world_prefix`` before the world's and the recorder's if given.
    ``rogue``: (a robot group, the rogue's arguments): that group's agents
    process carries the rogue (tests/peers/rogue_peer.py ... -- AGENTS_ARGUMENTS),
    and is ``Trial.rogue``.
    """
    common = trial_args(config, condition, iterations)
    trial = Trial()
    wprefix = list(prefix if world_prefix is None else world_prefix)
    kwargs = {"env": env} if env is not None else {}
    if bag is not None:
        trial.recorder = start_recorder(processes, config, condition, bag, iterations, wprefix, env)
        trial.recorder.wait_for("recorder ready", 60)
    recording = ("--wait-for-recorder",) if bag is not None else ()
    for group in robot_groups:
        agents = [*common, "--robots", group, *recording, *agents_extra]
        carries_rogue = rogue is not None and group == rogue[0]
        if carries_rogue:
            command = [sys.executable, str(ROGUE), *rogue[1], "--", *agents]
        else:
            command = module("ephem_agent.agents_main", *agents)
        trial.agents.append(start(processes, list(prefix) + command, **kwargs))
        if carries_rogue:
            trial.rogue = trial.agents[-1]
    trial.world = start(processes, wprefix + module("ephem_world.world_main", *common, *recording, *world_extra),
                        **kwargs)
    return trial


def stop(output: Output, name: str, timeout: float = 30, codes: tuple[int, ...] = (0,)) -> str:
    import signal

    if output.process.poll() is None:
        output.process.send_signal(signal.SIGINT)
    return output.finish(name, timeout, codes)


def cpu_ticks(pid: int) -> int:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])  # utime + stime


def wait_idle(pid: int, quiet: float = 1.0, timeout: float = 30.0) -> None:
    """Wait until a process has used no CPU for ``quiet`` seconds (a recorder drained its backlog)."""
    deadline = time.monotonic() + timeout
    last, since = cpu_ticks(pid), time.monotonic()
    while time.monotonic() < deadline:
        time.sleep(0.1)
        now = cpu_ticks(pid)
        if now - last > 1:  # more than 10 ms of CPU in 0.1 s: still working
            last, since = now, time.monotonic()
        elif time.monotonic() - since >= quiet:
            return


def finish_trial(trial: Trial, world_timeout: float) -> None:
    """Wait for the world, then for agents and recorder, which end by themselves on the world's end; all exit 0.

    The recorder drains the wire after the end until it holds the last step and every robot's final
    state (``RecordNode.holds_everything``, DRAIN_MAX at most): its own exit is the condition, so a
    recorder behind a flood is waited for, and one that never ends fails the test. An agents process
    waits up to ACK_WAIT for the recorder's acknowledgement of what it published, longer on a loaded
    machine: that bound, not a guess at the machine's speed, is what it is given.
    """
    from ephem_core.cli import ACK_WAIT, DRAIN_MAX

    assert trial.world is not None
    trial.world.finish("world", world_timeout)
    for i, agents in enumerate(trial.agents):
        agents.finish(f"agents{i}", ACK_WAIT + 30)
    if trial.recorder is not None:
        trial.recorder.finish("recorder", DRAIN_MAX + 30)


def rss_kb(pid: int) -> int:
    """Resident set size of a process, from /proc (kB)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


class RssSampler:
    """Samples the RSS of some processes every ``period`` seconds on a thread."""

    def __init__(self, pids: list[int], period: float = 0.25):
        self.pids = pids
        self.samples: dict[int, list[int]] = {pid: [] for pid in pids}
        self.period = period
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            for pid in self.pids:
                with contextlib.suppress(OSError):
                    self.samples[pid].append(rss_kb(pid))
            self._stop.wait(self.period)

    def __enter__(self) -> RssSampler:
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self.thread.join(5)


class ListSink:
    """A trial sink that keeps every (topic, step, message) of an inproc run."""

    def __init__(self):
        self.messages: list[tuple[str, int, Any]] = []

    def write(self, topic: str, step: int, message: Any) -> None:
        self.messages.append((topic, step, message))

    def close(self) -> None:
        pass


def inproc(config, condition: str, iterations: int | None = None, **overrides):
    """(spec, rows, messages) of the inproc run of a trial."""
    from ephem_bringup.engine import run_trial
    from ephem_core.config import load_experiment

    spec = load_experiment(config).spec(condition, 0, iterations)
    sink = ListSink()
    rows = run_trial(spec, sinks=[sink])
    return spec, rows, sink.messages


def without(rows: list[dict], columns=TRAFFIC_COLUMNS) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in columns} for row in rows]


def knowledge_messages(messages) -> set:
    """The queries and responses of a message list (dataclasses are hashable)."""
    return {m for topic, _, m in messages if topic in ("/knowledge/query", "/knowledge/response")}


def events_of(messages, kind: str | None = None) -> list:
    """KnowledgeState events (robot, step, event, colour) in a message list."""
    out = []
    for topic, _, m in messages:
        if topic.endswith("/knowledge") and (kind is None or m.event == kind):
            out.append(m)
    return out


def bag_messages(bag: Path) -> list[tuple[str, int, Any]]:
    from ephem_analysis.bags import iter_messages

    return [(topic, 0, m) for topic, _, m in iter_messages(bag)]


def wait_until(condition, timeout: float, period: float = 0.1) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(period)
    return condition()


def children_of(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(x) for x in text.split()]


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead for us
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def on(host: str) -> tuple[str, ...]:
    """The prefix that runs a command on ``host`` (scripts/netns-exec)."""
    return (str(SCRIPTS / "netns-exec"), host)
