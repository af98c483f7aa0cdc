"""Shared fixtures of the ephem test suite.

``ros_domain`` gives a test its own DDS world: a ROS_DOMAIN_ID that no other
test of this run, and no other run on this machine that uses this fixture,
holds at the same time, and discovery limited to this machine. It is set in
``os.environ`` for the test's duration, so every process the test starts
inherits it; ``ros_domain.env`` is the same environment as a dict.

``processes`` starts child processes (text pipes, own process group) and
kills whatever is still running when the test ends, passed, failed or timed
out, so no test leaves DDS participants behind.

Tiers (markers, pytest.ini): ``ros`` needs DDS (every test that uses
``ros_domain``, marked automatically); ``subprocess`` starts a process of its
own (marked by hand, or automatically through ``processes``); ``slow`` takes
more than a few seconds. A test that starts a process without either marker
fails (``_processes_only_where_marked``), so ``make check``
(``-m "not ros and not subprocess"``) is what it says.
"""

from __future__ import annotations

import contextlib
import importlib.util
import itertools
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Pure-Python tests also run without the colcon install (a bare `pytest`):
# fall back to the package sources, after whatever is installed.
for _package in ("ephem_core", "ephem_agent", "ephem_world", "ephem_analysis", "ephem_bringup"):
    _path = str(ROOT / "src" / _package)
    if _path not in sys.path:
        sys.path.append(_path)

from ephem_core.domain_ids import HIGHEST, PRIVATE_FIRST, try_lock  # noqa: E402  (after the path fallback)

# The project's one rule (ephem_core.domain_ids): 0..101, and 0 is everybody's
# default, so tests stay in 1..101.
DOMAIN_FIRST, DOMAIN_LAST = PRIVATE_FIRST, HIGHEST
_domains_taken = itertools.count()
_STRESS = pytest.StashKey[list]()  # the stress tier's load processes (--stress-load)


@dataclass
class RosDomain:
    domain_id: int
    env: dict[str, str] = field(repr=False)


def _lock_domain(first_choice: int) -> tuple[int, int]:
    """Take the first free domain id from ``first_choice`` on; (id, lock fd).

    A free id is one whose lock file no process holds: parallel pytest runs
    (and anything else that uses these lock files) never share a domain.
    """
    span = DOMAIN_LAST - DOMAIN_FIRST + 1
    deadline = time.monotonic() + 30.0
    while True:
        for offset in range(span):
            domain = DOMAIN_FIRST + (first_choice - DOMAIN_FIRST + offset) % span
            fd = try_lock(domain)
            if fd is not None:
                return domain, fd
        if time.monotonic() > deadline:
            raise RuntimeError(f"all ROS domain ids {DOMAIN_FIRST}..{DOMAIN_LAST} are held by other test processes")
        time.sleep(0.2)


def _first_choice() -> int:
    """Where this test starts looking for a free domain id.

    Each run starts somewhere else (its pid), and moves on by one per test, so a test does not take
    the id a test just left (whose killed processes' participants the DDS graph may still list until
    their lease ends). Under pytest-xdist, every worker of the run has a part of the range of its own,
    from the same start (the controller's pid), so the workers do not take each other's ids either.
    """
    span = DOMAIN_LAST - DOMAIN_FIRST + 1
    worker = os.environ.get("PYTEST_XDIST_WORKER")  # "gw0", "gw1", ... under xdist
    if worker is None:
        start = os.getpid() * 7
    else:
        workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
        start = os.getppid() * 7 + int(worker.removeprefix("gw")) * span // workers
    return DOMAIN_FIRST + (start + next(_domains_taken)) % span


@pytest.fixture
def ros_domain(monkeypatch: pytest.MonkeyPatch) -> Iterator[RosDomain]:
    if importlib.util.find_spec("rclpy") is None or importlib.util.find_spec("ephem_interfaces") is None:
        pytest.fail(
            "rclpy or ephem_interfaces is not importable: run the tests with `make test` (or after `source scripts/env.sh`)"
        )
    domain, fd = _lock_domain(_first_choice())
    try:
        monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
        monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        monkeypatch.delenv("ROS_STATIC_PEERS", raising=False)
        monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)  # deprecated in Jazzy; conflicts with the range
        monkeypatch.setenv("PYTHONUNBUFFERED", "1")
        yield RosDomain(domain_id=domain, env=dict(os.environ))
    finally:
        os.close(fd)  # releases the lock


@pytest.fixture
def processes() -> Iterator[Callable[..., subprocess.Popen]]:
    started: list[subprocess.Popen] = []

    def start(args: list[str], **kwargs) -> subprocess.Popen:
        kwargs.setdefault("stdout", subprocess.PIPE)
        kwargs.setdefault("stderr", subprocess.PIPE)
        kwargs.setdefault("stdin", subprocess.DEVNULL)
        kwargs.setdefault("text", True)
        process = subprocess.Popen(args, start_new_session=True, **kwargs)
        started.append(process)
        return process

    yield start
    for process in started:
        if process.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGKILL)
        with contextlib.suppress(subprocess.TimeoutExpired, ValueError):
            process.communicate(timeout=10)


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--stress-load", action="store_true",
                     help="keep every core busy for the whole run (make test-stress; tests/stress_load.py)")


def pytest_configure(config: pytest.Config) -> None:
    # Under pytest-xdist the controller keeps the load, not every worker as well.
    if config.getoption("--stress-load") and not hasattr(config, "workerinput"):
        import stress_load

        config.stash[_STRESS] = stress_load.start()


def pytest_unconfigure(config: pytest.Config) -> None:
    load = config.stash.get(_STRESS, None)
    if load is not None:
        import stress_load

        stress_load.stop(load)


def pytest_report_header(config: pytest.Config) -> str | None:
    load = config.stash.get(_STRESS, None)
    return None if load is None else f"stress load: {len(load)} busy processes, one per core, for the whole run"


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        fixtures = getattr(item, "fixturenames", ())
        if "ros_domain" in fixtures:
            item.add_marker(pytest.mark.ros)
        if "processes" in fixtures:
            item.add_marker(pytest.mark.subprocess)
    _long_modules_first(items)


def _long_modules_first(items: list[pytest.Item]) -> None:
    """Modules with a slow test first, then those with a DDS test, then the rest (each module's tests stay
    together and in their order, so a module-scoped fixture is made once): under pytest-xdist the longest
    tests start first instead of keeping one worker busy after the others ran out of work."""
    rank: dict[str, int] = {}
    for item in items:
        marks = {mark.name for mark in item.iter_markers()}
        here = 0 if "slow" in marks else 1 if "ros" in marks else 2
        rank[item.module.__name__] = min(rank.get(item.module.__name__, 2), here)
    items.sort(key=lambda item: rank[item.module.__name__])


@pytest.fixture(scope="session", autouse=True)
def _provenance_asked_once() -> None:
    """A bag's provenance names the git commit (``git describe``, once per process): asked here, before
    any test's guard below, so a test that only writes a bag starts no process of its own."""
    from ephem_analysis.bags.provenance import software_version

    software_version()


class UnmarkedProcessError(AssertionError):
    """A test outside the ``subprocess`` and ``ros`` tiers started a process."""


@pytest.fixture(autouse=True)
def _processes_only_where_marked(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> None:
    """``make check`` runs the tests that start no process: a test that starts one says so with its marker.

    Whatever starts a process here goes through one of these: subprocess.Popen (subprocess.run,
    asyncio, ...), multiprocessing's spawn and forkserver (``spawnv_passfds``) or ``os.fork``.
    """
    marks = {mark.name for mark in request.node.iter_markers()}
    if marks & {"subprocess", "ros"}:
        return

    def refuse(*_args: object, **_kwargs: object) -> None:
        raise UnmarkedProcessError(f"{request.node.nodeid} starts a process: mark it "
                                   "@pytest.mark.subprocess (or run it in this process)")

    import multiprocessing.util

    monkeypatch.setattr(subprocess.Popen, "__init__", refuse)
    monkeypatch.setattr(multiprocessing.util, "spawnv_passfds", refuse)
    monkeypatch.setattr(os, "fork", refuse)
