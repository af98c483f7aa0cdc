"""`swarm` holds its ROS domain's lock for the trial (issue 27, 7): two trials never share a domain unawares."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from ephem_bringup import swarm
from ephem_core import domain_ids
from ephem_core.errors import ConfigError


@pytest.fixture
def lock_dir(tmp_path, monkeypatch):
    monkeypatch.setattr(domain_ids, "LOCK_DIR", tmp_path)
    return tmp_path


def hold_in_another_process(lock_dir, domain: int, namespace: str = "") -> subprocess.Popen[str]:
    """A process that is not an ancestor of this one, holding ``domain``'s lock until its stdin closes."""
    code = ("import sys\nfrom pathlib import Path\nfrom ephem_core import domain_ids\n"
            f"domain_ids.LOCK_DIR = Path({str(lock_dir)!r})\n"
            f"assert domain_ids.try_lock({domain}, {namespace!r}) is not None\nprint('held', flush=True)\nsys.stdin.read()\n")
    holder = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert holder.stdout is not None
    assert holder.stdout.readline().strip() == "held"
    return holder


def test_a_domain_another_trial_holds_is_refused_naming_the_holder(lock_dir, monkeypatch):
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    holder = hold_in_another_process(lock_dir, 42)
    try:
        assert domain_ids.holder(42) == holder.pid
        with pytest.raises(ConfigError, match=rf"--domain-id 42: another trial holds this ROS domain \(pid {holder.pid}: "), \
                swarm.domain_of(42):
            pass
        monkeypatch.setenv("ROS_DOMAIN_ID", "42")
        with pytest.raises(ConfigError, match=r"ROS_DOMAIN_ID 42: another trial holds this ROS domain"), \
                swarm.domain_of(None):
            pass
    finally:
        holder.communicate("")


def test_no_domain_given_takes_a_free_one_and_holds_it(lock_dir, monkeypatch):
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    holder = hold_in_another_process(lock_dir, domain_ids.PRIVATE_FIRST)
    try:
        with swarm.domain_of(None) as domain:
            assert domain_ids.PRIVATE_FIRST < domain <= domain_ids.HIGHEST
            assert domain_ids.holder(domain) == os.getpid()
            assert domain_ids.try_lock(domain) is None  # held: a second trial cannot take it
        fd = domain_ids.try_lock(domain)  # released at the end of the trial
        assert fd is not None
        os.close(fd)
    finally:
        holder.communicate("")


def test_a_domain_held_by_the_process_that_started_swarm_is_its_own(lock_dir, monkeypatch):
    """The tests and scripts/demo reserve a domain, then start swarm on it."""
    fd = domain_ids.try_lock(17)
    assert fd is not None
    try:
        monkeypatch.setenv("ROS_DOMAIN_ID", "17")
        with swarm.domain_of(None) as domain:
            assert domain == 17
    finally:
        os.close(fd)


def test_trials_in_different_namespaces_share_a_domain(lock_dir, monkeypatch):
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    holders = [hold_in_another_process(lock_dir, 42), hold_in_another_process(lock_dir, 42, "/swarm_a")]
    try:
        with swarm.domain_of(42, "/swarm_b") as domain:
            assert domain == 42
        with pytest.raises(ConfigError, match="another trial holds namespace /swarm_a of this ROS domain"), \
                swarm.domain_of(42, "/swarm_a"):
            pass
    finally:
        for holder in holders:
            holder.communicate("")
