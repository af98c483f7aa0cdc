"""Shared fixtures of the ephem test suite.

``ros_domain`` gives a test its own DDS world: a ROS_DOMAIN_ID that no other
test of this run, and no other run on this machine that uses this fixture,
holds at the same time, and discovery limited to this machine. It is set in
``os.environ`` for the test's duration, so every process the test starts
inherits it; ``ros_domain.env`` is the same environment as a dict.

``processes`` starts child processes (text pipes, own process group) and
kills whatever is still running when the test ends, passed, failed or timed
out, so no test leaves DDS participants behind.

Tests that use ``ros_domain`` are marked ``ros`` automatically
(``pytest -m "not ros"`` skips everything that needs DDS).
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


@pytest.fixture
def ros_domain(monkeypatch: pytest.MonkeyPatch) -> Iterator[RosDomain]:
    if importlib.util.find_spec("rclpy") is None or importlib.util.find_spec("ephem_interfaces") is None:
        pytest.fail(
            "rclpy or ephem_interfaces is not importable: run the tests with `make test` (or after `source scripts/env.sh`)"
        )
    span = DOMAIN_LAST - DOMAIN_FIRST + 1
    first_choice = DOMAIN_FIRST + (os.getpid() * 7 + next(_domains_taken)) % span
    domain, fd = _lock_domain(first_choice)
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
    if config.getoption("--stress-load"):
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
        if "ros_domain" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.ros)
