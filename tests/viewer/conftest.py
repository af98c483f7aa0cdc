"""Fixtures of the viewer tests: a headless Chromium (installed on first use), artefacts, a small bag."""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FIVE = str(ROOT / "tests" / "data" / "five_robots.yaml")
ARTIFACTS = ROOT / "test-artifacts"
INSTALL = ROOT / "scripts" / "install-chromium"


def chromium_path() -> str:
    return os.environ.get("EPHEM_CHROMIUM", "/usr/bin/chromium")


@pytest.fixture(scope="session")
def chromium_binary() -> str:
    """Debian's chromium; scripts/install-chromium runs first when it is missing (CI runs as root)."""
    binary = chromium_path()
    if not os.access(binary, os.X_OK):
        try:
            result = subprocess.run(["bash", str(INSTALL)], capture_output=True, text=True, timeout=900)
        except subprocess.TimeoutExpired:
            pytest.skip(f"{binary} is missing and scripts/install-chromium took over 900 s")
        if result.returncode != 0 or not os.access(binary, os.X_OK):
            pytest.skip(f"{binary} is missing and scripts/install-chromium failed (apt): "
                        f"{(result.stderr or result.stdout).strip()[-400:]}")
    return binary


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
    from ephem_analysis.bag_writer import BagWriter
    from ephem_world.engine import run_trial
    from ephem_world.experiment import load_experiment

    spec = load_experiment(FIVE).spec("view", 0)
    path = tmp_path_factory.mktemp("viewer-bag") / spec.name
    with BagWriter(path, spec.to_dict()) as writer:
        run_trial(spec, sinks=[writer])
    return path
