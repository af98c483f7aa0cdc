"""Fixtures of the robustness tests."""

from __future__ import annotations

import os
import shutil
import subprocess

import pytest

from .helpers import SCRIPTS


@pytest.fixture
def hosts():
    """Two network namespaces joined by a veth pair (scripts/netns-up); skipped, with the reason, where
    the machine does not allow them."""
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root (CAP_NET_ADMIN, CAP_SYS_ADMIN)")
    if shutil.which("ip") is None and shutil.which("apt-get") is None:
        pytest.skip("no iproute2 (`ip`) and no apt-get to install it")
    tag = f"{os.getpid() % 100000}"
    a, b = f"eph{tag}a", f"eph{tag}b"
    up = subprocess.run([str(SCRIPTS / "netns-up"), a, b], capture_output=True, text=True, timeout=300)
    if up.returncode != 0:
        subprocess.run([str(SCRIPTS / "netns-down"), a, b], capture_output=True)
        pytest.skip(f"cannot create network namespaces here: {(up.stderr or up.stdout).strip()[-300:]}")
    try:
        yield a, b
    finally:
        subprocess.run([str(SCRIPTS / "netns-down"), a, b], capture_output=True, timeout=60)
