"""Fixtures of the viewer tests: a headless Chromium (installed on first use), artefacts, a small bag."""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from .helpers import FIVE, ROOT

ARTIFACTS = ROOT / "test-artifacts"
INSTALL = ROOT / "scripts" / "install-chromium"


def chromium_path() -> str:
    return os.environ.get("EPHEM_CHROMIUM", "/usr/bin/chromium")


_install: dict[str, str] = {}  # "reason" once an install was tried and failed


def ensure_chromium(say=None) -> str:
    """'' when the browser is there (installing it first if needed), else why it is not."""
    binary = chromium_path()
    if os.access(binary, os.X_OK):
        return ""
    if "reason" not in _install:
        if say is not None:
            say(f"tests/viewer: {binary} is missing; running scripts/install-chromium (apt-get, once)")
        try:
            result = subprocess.run(["bash", str(INSTALL)], capture_output=True, text=True, timeout=900,
                                    env={**os.environ, "EPHEM_CHROMIUM": binary})
            detail = (result.stderr or result.stdout).strip()[-400:]
            failed = result.returncode != 0 or not os.access(binary, os.X_OK)
        except subprocess.TimeoutExpired:
            detail, failed = "took over 900 s", True
        _install["reason"] = f"{binary} is missing and scripts/install-chromium failed: {detail}" if failed else ""
    return _install["reason"]


def pytest_collection_finish(session: pytest.Session) -> None:
    # Install before the first test runs, so apt's minutes do not count against a test's timeout.
    if any("chromium_binary" in getattr(item, "fixturenames", ()) for item in session.items):
        reporter = session.config.pluginmanager.get_plugin("terminalreporter")
        ensure_chromium(reporter.write_line if reporter is not None else None)


@pytest.fixture(scope="session")
def chromium_binary() -> str:
    """Debian's chromium; scripts/install-chromium runs first when it is missing (CI runs as root)."""
    reason = ensure_chromium()
    if reason:
        pytest.skip(reason)
    return chromium_path()


@pytest.fixture
def browser(chromium_binary: str, tmp_path: Path) -> Iterator[Callable[..., object]]:
    """``browser()`` starts a fresh headless Chromium (own profile); all are closed at the end."""
    from .cdp import Chromium

    opened: list[Chromium] = []

    def start(**kwargs) -> Chromium:
        profile = tmp_path / f"chromium-profile-{len(opened)}"
        profile.mkdir()
        chrome = Chromium(chromium_binary, profile, log=tmp_path / f"chromium-{len(opened)}.log", **kwargs)
        opened.append(chrome)
        return chrome

    yield start
    for chrome in opened:
        chrome.close()


@pytest.fixture
def artifact() -> Callable[[Path, str], Path]:
    """``artifact(path, name)``: copy a file made under the test's tmp dir to test-artifacts/NAME."""

    def keep(path: Path, name: str) -> Path:
        ARTIFACTS.mkdir(exist_ok=True)
        target = ARTIFACTS / name
        shutil.copyfile(path, target)
        return target

    return keep


@pytest.fixture(scope="session")
def five_robot_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A bag of the 5-robot trial (1500 iterations, a world state every 10), made in-process."""
    from ephem_analysis.bags import BagWriter
    from ephem_bringup.engine import run_trial
    from ephem_core.config import load_experiment

    spec = load_experiment(FIVE).spec("view", 0)
    path = tmp_path_factory.mktemp("viewer-bag") / spec.name
    with BagWriter(path, spec.to_dict()) as writer:
        run_trial(spec, sinks=[writer])
    return path
