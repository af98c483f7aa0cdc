"""``swarm``: one trial on the ROS backend, as separate processes.

    swarm --config config/demo.yaml --condition demo --trial 0 --out runs/demo

Starts the recorder, the agents (split into ``--agent-processes`` processes)
and the world, and relays the world's progress. When the world is done the
agents and the recorder exit by themselves (the world announces the end);
whatever is still running then gets SIGINT (the recorder finalises its
bag), and a recorder still draining within its own limit is never killed.
Ctrl-C stops everything the same way. Every process of the trial gets the
same ``ROS_DOMAIN_ID`` (``--domain-id``), so trials on different domains
never hear each other; ``--namespace /swarm_a`` runs every
process in that ROS namespace, so trials in different namespaces share one
domain without hearing each other.

Exit status: 0 for a clean trial (complete bag, nothing perturbed); 2 when a
part failed; 3 when the trial ran but is not clean (robots missing, barrier
timeouts, foreign messages, steps missing: the reasons are printed); 130 /
143 when interrupted by SIGINT / SIGTERM.
"""

from __future__ import annotations

import argparse
import itertools
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import IO, Any, NoReturn

from ephem_core.cli import (ACK_WAIT, COMMAND_TIMEOUT, DRAIN_MAX, EXIT_NOT_CLEAN, TEARDOWN_HUNG, TRANSPORTS,
                            add_transport_argument, add_trial_arguments, barrier_timeout as barrier_timeout_of,
                            check_barrier_timeout, load_trial, output_path, positive_seconds, run_main, trial_arguments)
from ephem_core import domain_ids, trial_key
from ephem_core.domain_ids import check_domain_id, domain_id_from_env
from ephem_core.errors import ConfigError, EphemError
from ephem_core.integrity import Verdict
from ephem_core.progress import with_eta
from ephem_core.topics import check_namespace
from ephem_core.config import TrialSpec, load_experiment
from ephem_bringup.discovery import DiscoveryServer
from ephem_bringup.spawn import popen


POLL = 0.2  # s between looks at the children while the world is quiet
# After the world's end: how long agents get to exit by themselves, and how long the recorder gets (its own
# drain limit plus a margin) before a SIGINT; a recorder still running STOP_MARGIN after that SIGINT is killed.
AGENTS_GRACE = 10.0
STOP_MARGIN = 20.0
RECORDER_GRACE = DRAIN_MAX + STOP_MARGIN
# How long the world and agents get to exit by themselves (they wait up to ACK_WAIT for the recorder's
# acknowledgements of their last messages first).
STOP_GRACE = ACK_WAIT + STOP_MARGIN
EARLY_EXIT_GRACE = 5.0  # s a child may be gone before the world's "finished" line is read


class SwarmError(EphemError):
    """A process of the trial failed."""


@dataclass
class Processes:
    procs: dict[str, subprocess.Popen[Any]] = field(default_factory=dict)
    signalled: set[str] = field(default_factory=set)
    killed: set[str] = field(default_factory=set)  # by stop(), after its timeout

    def start(self, name: str, args: list[str], env: dict[str, str], log: Path) -> subprocess.Popen[bytes]:
        """``python -m args`` with stdout and stderr to ``log`` (the child holds the file; we close our copy)."""
        with open(log, "w") as handle:
            return self._popen(name, args, env, stdout=handle)

    def start_piped(self, name: str, args: list[str], env: dict[str, str]) -> subprocess.Popen[str]:
        """``python -m args`` with its output (text) on a pipe to us: the world, whose progress we relay."""
        return self._popen(name, args, env, stdout=subprocess.PIPE, text=True)

    def _popen(self, name: str, args: list[str], env: dict[str, str], **options: Any) -> subprocess.Popen[Any]:
        proc = self.procs[name] = popen([sys.executable, "-m", *args], env=env, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL, **options)
        return proc

    def dead_helper(self, main: str, main_finished: bool = True) -> str | None:
        """A child other than ``main`` that has exited non-zero, if any; before ``main`` has finished,
        one that has exited at all (agents or a recorder that took a forged end of the trial)."""
        for name, proc in self.procs.items():
            code = proc.poll()
            if name == main or code is None:
                continue
            if not main_finished or code not in (0, TEARDOWN_HUNG, EXIT_NOT_CLEAN if name == "recorder" else 0):
                return name  # (a recorder's 3 is its bag's verdict, said once the trial is over)
        return None

    def interrupt(self, name: str) -> None:
        """SIGINT to one child; remembered, so its exit 130 is not taken for the user's Ctrl-C."""
        proc = self.procs.get(name)
        if proc is not None and proc.poll() is None:
            self.signalled.add(name)
            proc.send_signal(signal.SIGINT)

    def interrupted_by_user(self) -> bool:
        """A child ended by a SIGINT we did not send: Ctrl-C reached the whole process group."""
        return any(p.returncode in (130, -signal.SIGINT) for name, p in self.procs.items()
                   if name not in self.signalled)

    def stop(self, names: list[str], timeout: float = 10.0) -> None:
        """SIGINT to these children; those still running after ``timeout`` seconds are killed."""
        for name in names:
            self.interrupt(name)
        self.wait_for_exit(names, timeout, kill=True)

    def wait_for_exit(self, names: list[str], timeout: float, kill: bool = False) -> None:
        """Let these children exit by themselves, for ``timeout`` seconds at most (``kill``: then kill them)."""
        deadline = time.monotonic() + timeout
        for name in names:
            if (proc := self.procs.get(name)) is None:
                continue
            try:
                proc.wait(max(0.1 if kill else 0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                if kill:
                    proc.kill()
                    proc.wait()
                    self.killed.add(name)

    def failures(self, finished: bool = False) -> list[str]:
        """Children that failed; after a finished trial, one we stopped with SIGINT did not fail,
        and the recorder's ``EXIT_NOT_CLEAN`` is the bag's verdict, reported as such."""
        def failed(name: str, code: int | None) -> bool:
            if code in (0, None):
                return False
            if finished and name in self.signalled and code in (130, -signal.SIGINT):
                return False
            # An agents process killed while shutting down after the trial lost nothing (robots record
            # nothing themselves; the recorder stops after them): hundreds of robot nodes take minutes to
            # take down their endpoints.
            if finished and name in self.killed and name.startswith("agents"):
                return False
            if finished and code == TEARDOWN_HUNG:
                return False  # its part was done; its watchdog ended a teardown hung in Fast DDS (hung_in_teardown)
            return not (name == "recorder" and code == EXIT_NOT_CLEAN)

        return [f"{name} exited with {p.returncode}" for name, p in self.procs.items() if failed(name, p.returncode)]

    def hung_in_teardown(self) -> list[str]:
        """Children their own watchdog ended in their teardown (``cli.TEARDOWN_HUNG``)."""
        return [name for name, p in self.procs.items() if p.returncode == TEARDOWN_HUNG]


def _read_lines(stream: IO[str], lines: queue.Queue[str | None]) -> None:
    for line in stream:
        lines.put(line)
    lines.put(None)  # end of file: the world has exited (or closed its output)


def relay(world: subprocess.Popen[str], processes: Processes, log: Path, label: str, quiet: bool) -> bool:
    """Copy the world's output to ``log`` and its progress to stderr until it exits; whether it said it
    finished the trial.

    Every ``POLL`` seconds, whether or not the world printed anything, the
    other children are looked at: when one has died (an agents process that
    crashed at start-up, say) the world is stopped at once instead of waiting
    for its start-up timeout.
    """
    lines: queue.Queue[str | None] = queue.Queue()
    threading.Thread(target=_read_lines, args=(world.stdout, lines), daemon=True).start()
    stopping = False
    finished = False  # the world printed "finished N iterations"
    early_exit: float | None = None  # when a child was first seen gone before that
    # Line-buffered: the log shows the trial as it goes (tail -f world.log).
    with open(log, "w", buffering=1) as world_log:
        while True:
            try:
                line = lines.get(timeout=POLL)
            except queue.Empty:
                line = ""
            if line is None:
                break
            if line:
                world_log.write(line)
                if line.startswith("progress") and not quiet:
                    # One line rewritten in place on a terminal, a line each in a log.
                    start, end = ("\r", "") if sys.stderr.isatty() else ("", "\n")
                    print(f"{start}{label}: {with_eta(line.strip())}", end=end, file=sys.stderr, flush=True)
            finished = finished or line.startswith("finished ")
            if not stopping and processes.dead_helper("world") is not None:
                stopping = True
                processes.interrupt("world")
            elif not stopping and not finished and (gone := processes.dead_helper("world", False)) is not None:
                # A child left while the world runs: the world prints "finished" before it announces the
                # end, so a child that took the genuine end finds that line here within moments.
                early_exit = early_exit or time.monotonic()
                if time.monotonic() - early_exit > EARLY_EXIT_GRACE:
                    print(f"{label}: {gone} left before the world finished the trial (a forged end of the "
                          "trial?); stopping the world", file=sys.stderr)
                    stopping = True
                    processes.interrupt("world")
    world.wait()
    return finished


def split_robots(n: int, groups: int) -> list[str]:
    """Contiguous robot ranges for ``groups`` processes, e.g. ['0-24', '25-49']."""
    groups = max(1, min(groups, n))
    bounds = [round(i * n / groups) for i in range(groups + 1)]
    return [f"{a}-{b - 1}" for a, b in itertools.pairwise(bounds) if b > a]


def run_trial_ros(
    config: str | Path,
    condition: str,
    trial: int,
    bag_path: str | Path | None,
    domain_id: int,
    iterations: int | None = None,
    agent_processes: int = 1,
    storage: str = "mcap",
    command_timeout: float = COMMAND_TIMEOUT,
    log_dir: str | Path | None = None,
    quiet: bool = False,
    transport: str = TRANSPORTS[0],
    discovery_server: str | None = None,
    overrides: list[str] | tuple[str, ...] = (),
    namespace: str | None = None,
    start_timeout: float | None = None,
    barrier_timeout: float | None = None,
) -> Verdict | None:
    """Run one ROS trial to completion; raises SwarmError if a part failed.

    Returns the bag's verdict (clean, or why not), None without a recorder.
    ``discovery_server``: an address to run a Fast DDS discovery server on
    for this trial (``ephem_bringup.discovery``), every process its client.
    ``overrides`` are ``--set`` texts, passed on to every process of the trial.
    ``namespace``: the ROS namespace of every process (``-r __ns:=...``).
    ``barrier_timeout``: the agents' ``--barrier-timeout`` (None: ``cli.barrier_timeout(command_timeout)``,
    so that the barrier gives up before the world does).
    ``start_timeout``: the world's ``--start-timeout`` (None: its default, 60 s + 0.5 s per robot).
    """
    spec = load_experiment(config, overrides).spec(condition, trial, iterations)
    check_domain_id(domain_id)
    logs = Path(log_dir) if log_dir else (Path(bag_path).parent if bag_path else Path("."))
    logs.mkdir(parents=True, exist_ok=True)
    common = trial_arguments(config, spec.condition, trial, iterations, overrides)
    ros_args = [] if namespace is None else ["--ros-args", "-r", f"__ns:={check_namespace(namespace)}"]
    barrier = barrier_timeout_of(command_timeout) if barrier_timeout is None else barrier_timeout
    launch = Launch(common, ros_args, bag_path, storage, transport, barrier, command_timeout, start_timeout)
    processes = Processes()
    interrupted = False
    world_finished = False
    log_error = ""
    env = trial_environment(domain_id)
    server, world_env = _with_discovery_server(discovery_server, env, transport, logs)
    try:
        world_finished = start_and_relay(processes, launch.command_lines(len(spec.kinds), agent_processes), env,
                                         world_env, logs, spec.name, quiet)
    except KeyboardInterrupt:
        interrupted = True
    except OSError as error:  # our own log files (e.g. a full disk); the children are stopped below
        log_error = f"cannot write the logs in {logs} ({error.strerror or error})"
    finally:
        finished = stop_all(processes, len(spec.kinds), interrupted, world_finished)
        if server is not None:
            server.stop()
    return _outcome(processes, finished, interrupted, log_error, spec, logs, bag_path)


@dataclass(frozen=True)
class Launch:
    """What the processes of one ROS trial are started with: their ``python -m`` command lines."""

    common: list[str]  # the trial (--config, --condition, --trial, --set, --iterations), the same for all
    ros_args: list[str]  # last on every command line: each process passes its --ros-args tail to rclpy
    bag_path: str | Path | None
    storage: str
    transport: str
    barrier_timeout: float
    command_timeout: float
    start_timeout: float | None

    def command_lines(self, robots: int, agent_processes: int) -> dict[str, list[str]]:
        """Process name -> its command line, in the order they start: the recorder, the agents, the world."""
        lines: dict[str, list[str]] = {}
        if self.bag_path is not None:
            lines["recorder"] = ["ephem_analysis.record_main", *self.common, "--out", str(self.bag_path),
                                 "--storage", self.storage, *self.ros_args]
        recording = ["--wait-for-recorder"] if self.bag_path is not None else []
        for i, span in enumerate(split_robots(robots, agent_processes)):
            lines[f"agents{i}"] = ["ephem_agent.agents_main", *self.common, "--robots", span, *recording,
                                   "--barrier-timeout", str(self.barrier_timeout), "--transport", self.transport,
                                   *self.ros_args]
        world = ["ephem_world.world_main", *self.common, "--command-timeout", str(self.command_timeout),
                 "--transport", self.transport, *recording]
        if self.start_timeout is not None:
            world += ["--start-timeout", str(self.start_timeout)]
        lines["world"] = world + self.ros_args
        return lines


def trial_environment(domain_id: int) -> dict[str, str]:
    """The environment of every process of a trial: its domain, and a fresh key for it and no one else."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    # In the environment: a command line shows in `ps`. What a process without the key publishes is
    # refused (ephem_core.trial_key, docs/robustness.md).
    env[trial_key.KEY_ENV] = trial_key.key_text(trial_key.new_key())
    return env


def _with_discovery_server(address: str | None, env: dict[str, str], transport: str,
                           logs: Path) -> tuple[DiscoveryServer | None, dict[str, str]]:
    """(the trial's discovery server, started, or None; the world's environment); ``env`` made its clients'."""
    if address is None:
        return None, env
    server = DiscoveryServer(address, logs / "discovery.log").start()
    env.update(server.environment)
    # per-robot: the world reads the knowledge topics' readers off the graph
    return server, (dict(env, ROS_SUPER_CLIENT="TRUE") if transport == "per-robot" else env)


def start_and_relay(processes: Processes, lines: dict[str, list[str]], env: dict[str, str],
                    world_env: dict[str, str], logs: Path, label: str, quiet: bool) -> bool:
    """Start every process of the trial (the world last), then relay the world's output until it exits;
    whether the world said it finished the trial."""
    for name, args in lines.items():
        if name != "world":
            processes.start(name, args, env, logs / f"{name}.log")
    world = processes.start_piped("world", lines["world"], world_env)
    finished = relay(world, processes, logs / "world.log", label, quiet)
    if not quiet and sys.stderr.isatty():
        print(file=sys.stderr)
    return finished


def stop_all(processes: Processes, robots: int, interrupted: bool, world_finished: bool = False) -> bool:
    """Every child ended, in order (the recorder last); whether the world finished the trial (it exited 0,
    or said so and then hung in its teardown: ``world_finished``)."""
    names = [n for n in processes.procs if n.startswith("agents")]
    world_proc = processes.procs.get("world")
    code = None if world_proc is None else world_proc.poll()
    finished = not interrupted and (code == 0 or (code == TEARDOWN_HUNG and world_finished))
    if finished:  # the world announced the end: agents and recorder exit by themselves
        processes.wait_for_exit(names, AGENTS_GRACE + 0.1 * robots)
        processes.wait_for_exit(["recorder"], RECORDER_GRACE)
    # An agents process takes its robot nodes down one by one, each endpoint's removal announced to every
    # participant: seconds per hundred robots, and tens of seconds for ten robots on a machine loaded many
    # times over (seen: 13 s was not enough). The kill is a hang guard, not a speed limit, so it waits far
    # longer than that.
    processes.stop(["world", *names], timeout=STOP_GRACE + 0.5 * robots)
    processes.stop(["recorder"], timeout=RECORDER_GRACE)
    return finished


def _outcome(processes: Processes, finished: bool, interrupted: bool, log_error: str, spec: TrialSpec, logs: Path,
             bag_path: str | Path | None) -> Verdict | None:
    """The bag's verdict; SwarmError if a part failed, KeyboardInterrupt if the trial was interrupted."""
    # Ctrl-C reaches the whole process group: a child that ended by SIGINT before we saw ours is the same
    # interruption, not a failure.
    if interrupted or processes.interrupted_by_user():
        raise KeyboardInterrupt
    failures = processes.failures(finished) + ([log_error] if log_error else [])
    if finished and not failures:
        for name in processes.hung_in_teardown():
            print(f"{spec.name}: {name}'s teardown hung (Fast DDS) and its watchdog ended it, after its part of "
                  f"the trial was done (its log has every thread's stack)", file=sys.stderr, flush=True)
    if failures:
        raise SwarmError(f"{spec.name}: " + "; ".join(failures) + f" (logs in {logs})")
    if bag_path is None:
        return None
    from ephem_analysis.bags import BagError, read_bag

    try:
        return read_bag(bag_path).verdict
    except BagError as error:
        raise SwarmError(f"{spec.name}: {error}") from None


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``swarm``."""
    parser = argparse.ArgumentParser(prog="swarm", description=__doc__.split("\n\n")[0].replace("``", ""))
    add_trial_arguments(parser)
    parser.add_argument("--out", default="runs/swarm", help="output folder: the bag and the logs (default runs/swarm)")
    parser.add_argument("--agent-processes", type=int, default=1, help="processes the robots are split into (default 1)")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS_DOMAIN_ID of every process of the trial, 0..101, held with its lock for the "
                             "trial (default: $ROS_DOMAIN_ID if set, else a free one of 1..101)")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="bag storage (default mcap)")
    parser.add_argument("--command-timeout", type=float, default=COMMAND_TIMEOUT,
                        help=f"seconds the world waits for a robot's command before treating it as idle "
                             f"(default {COMMAND_TIMEOUT:g})")
    parser.add_argument("--no-record", action="store_true", help="run without a recorder (default: record)")
    add_transport_argument(parser)
    parser.add_argument("--discovery-server", nargs="?", const="127.0.0.1", metavar="ADDRESS",
                        help="run a Fast DDS discovery server for the trial (on ADDRESS, default 127.0.0.1) and "
                             "make every process its client: start-up of large swarms (docs/performance.md)")
    parser.add_argument("--namespace", default=None, metavar="NS",
                        help="ROS namespace of every process of the trial, e.g. /swarm_a: trials in different "
                             "namespaces can share a domain (default: the root namespace)")
    parser.add_argument("--barrier-timeout", type=float, default=None, metavar="SECONDS",
                        help="passed on to the agents: seconds a step waits for its knowledge messages "
                             "(default: half the --command-timeout, so that it gives up first)")
    parser.add_argument("--start-timeout", type=float, default=None, metavar="SECONDS",
                        help="passed on to the world: seconds to wait for the robots (default 60 + 0.5 per robot)")
    return parser


def checked_arguments(args: argparse.Namespace) -> tuple[AbstractContextManager[int], Path, TrialSpec, Path | None]:
    """(the domain to claim (:func:`domain_of`), output folder (created), trial spec, bag path or None);
    ConfigError names a bad argument."""
    if args.namespace is not None:
        check_namespace(args.namespace)
    domain_claim = domain_of(args.domain_id, args.namespace or "")
    if args.agent_processes < 1:
        raise ConfigError(f"--agent-processes: must be >= 1, got {args.agent_processes}")
    positive_seconds(args.command_timeout, "--command-timeout")
    if args.barrier_timeout is not None:
        check_barrier_timeout(args.barrier_timeout, args.command_timeout)
    out = output_path(args.out)
    spec = load_trial(args)
    bag = None if args.no_record else output_path(str(out / spec.name))
    if bag is not None and bag.exists():
        raise ConfigError(f"{bag}: already exists; choose another --out or remove it")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigError(f"--out {out}: cannot create ({error.strerror})") from None
    return domain_claim, out, spec, bag


def main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    domain_claim, out, spec, bag = checked_arguments(args)
    start = time.monotonic()
    terminated: list[int] = []

    def on_sigterm(signum: int, frame: FrameType | None) -> NoReturn:
        # SIGTERM stops the trial like Ctrl-C: children stopped, bag finalised.
        terminated.append(signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_sigterm)
    try:
        with domain_claim as domain_id:
            print(f"[swarm] {spec.name} on ROS domain {domain_id}", file=sys.stderr, flush=True)
            verdict = run_trial_ros(args.config, spec.condition, args.trial, bag, domain_id, args.iterations,
                                    args.agent_processes, args.storage, args.command_timeout, log_dir=out,
                                    transport=args.transport, discovery_server=args.discovery_server,
                                    overrides=args.overrides, namespace=args.namespace,
                                    start_timeout=args.start_timeout, barrier_timeout=args.barrier_timeout)
    except KeyboardInterrupt:
        print(f"{spec.name}: {'terminated' if terminated else 'interrupted'} after "
              f"{time.monotonic() - start:.1f} s; the trial is incomplete; "
              f"bag (finalised): {bag if bag else '(not recorded)'}; logs: {out}", file=sys.stderr)
        return 128 + signal.SIGTERM if terminated else 130
    print(f"{spec.name}: {spec.iterations} iterations in {time.monotonic() - start:.1f} s; "
          f"bag: {bag if bag else '(not recorded)'}; logs: {out}")
    if verdict is not None and not verdict.clean:
        print(f"{spec.name}: the trial is {verdict.status}: " + "; ".join(verdict.reasons), file=sys.stderr)
        return EXIT_NOT_CLEAN
    return 0


def domain_of(chosen: int | None, namespace: str = "") -> AbstractContextManager[int]:
    """The trial's ROS domain, held with its lock (ephem_core.domain_ids) while the trial runs: ``--domain-id``
    or ``$ROS_DOMAIN_ID`` if given (refused at once, naming the holder, if another trial holds it; with
    ``--namespace``, the lock of that namespace in the domain), else a free one of 1..101, as ``sweep``
    takes. Two trials on one domain and namespace hear each other's messages."""
    if chosen is None and not os.environ.get("ROS_DOMAIN_ID", "").strip():
        return domain_ids.claimed(domain_ids.PRIVATE_FIRST)
    if chosen is None:
        return domain_ids.held(domain_id_from_env(), "ROS_DOMAIN_ID", namespace)
    return domain_ids.held(check_domain_id(chosen), namespace=namespace)


def entry_point() -> None:
    run_main(main)


if __name__ == "__main__":
    entry_point()
