"""``ROS_DOMAIN_ID``: the one rule that swarm, sweep, ``scripts/demo`` and the tests apply.

Fast DDS puts domain ``d`` on UDP ports from ``7400 + 250 d``. From ``d = 102``
on, those ports fall into Linux's ephemeral range (32768-60999), where the
kernel may have handed them to another socket already; above 232 they pass
65535. So ephem accepts 0..101, the range the ROS 2 documentation calls safe
on every platform. 0 is everybody's default; a run that wants a domain of its
own picks one in 1..101 (:func:`pick_free`), and the tests lock theirs with
the same lock files (:func:`try_lock`), so a demo never lands on a domain a
test holds.
"""

from __future__ import annotations

import fcntl
import os
import random
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ephem_core.errors import ConfigError

__all__ = ["DEFAULT", "HIGHEST", "LOWEST", "PRIVATE_FIRST", "check_domain_id", "claimed", "domain_id_from_env",
           "held", "holder", "pick_free", "try_lock"]

LOWEST = 0
HIGHEST = 101
DEFAULT = 0
PRIVATE_FIRST = 1  # the lowest id a run takes for itself (0 is the shared default)
LOCK_DIR = Path(tempfile.gettempdir())


def check_domain_id(value: int, what: str = "--domain-id") -> int:
    """``value`` if it is a usable ROS_DOMAIN_ID, else a ConfigError naming ``what``."""
    if not LOWEST <= value <= HIGHEST:
        raise ConfigError(f"{what}: must be in {LOWEST}..{HIGHEST} (safe on every platform), got {value}")
    return value


def domain_id_from_env(environ: dict[str, str] | None = None) -> int:
    """``ROS_DOMAIN_ID`` of the environment (DEFAULT when unset), checked."""
    text = (os.environ if environ is None else environ).get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return DEFAULT
    try:
        value = int(text)
    except ValueError:
        raise ConfigError(f"ROS_DOMAIN_ID: not an integer: {text!r}") from None
    return check_domain_id(value, "ROS_DOMAIN_ID")


def lock_path(domain: int, namespace: str = "") -> Path:
    """The lock file of ``domain``, or of one ROS namespace in it (trials in different namespaces
    share a domain without hearing each other)."""
    inside = namespace.strip("/").replace("/", ".")
    return LOCK_DIR / (f"ephem-ros-domain-{domain}-{inside}.lock" if inside else f"ephem-ros-domain-{domain}.lock")


def try_lock(domain: int, namespace: str = "") -> int | None:
    """Take the lock file of ``domain``: its fd (held until closed), or None if another process holds it.

    The holder writes its pid into the file, so that a refusal can name it (:func:`holder`).
    """
    fd = os.open(lock_path(domain, namespace), os.O_CREAT | os.O_RDWR, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return fd


def holder(domain: int, namespace: str = "") -> int | None:
    """The pid of the process holding ``domain``'s lock, as it wrote it (None if unknown)."""
    try:
        return int(lock_path(domain, namespace).read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def _ancestors() -> set[int]:
    """This process and the processes that started it (from /proc; just this one where there is none)."""
    found = {os.getpid()}
    pid = os.getppid()
    while pid > 1 and pid not in found:
        found.add(pid)
        try:
            pid = int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            break
    return found


def _process_name(pid: int | None) -> str:
    if pid is None:
        return "a process that did not write its pid"
    try:
        command = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
    except OSError:
        command = ""
    return f"pid {pid}" + (f": {command[:120]}" if command else "")


@contextmanager
def held(domain: int, what: str = "--domain-id", namespace: str = "") -> Iterator[int]:
    """Hold ``domain``'s lock while the block runs, or a ConfigError naming the process that holds it.

    A domain held by a process that started this one (a test, ``scripts/demo``) was
    taken for this run: it is used as it is.
    """
    fd = try_lock(domain, namespace)
    if fd is None:
        pid = holder(domain, namespace)
        if pid is not None and pid in _ancestors():
            yield domain
            return
        where = f"namespace {namespace} of this ROS domain" if namespace.strip("/") else "this ROS domain"
        raise ConfigError(f"{what} {domain}: another trial holds {where} ({_process_name(pid)}); "
                          "choose another id, or leave it out to take a free one")
    try:
        yield domain
    finally:
        os.close(fd)


@contextmanager
def claimed(base: int, highest: int = HIGHEST) -> Iterator[int]:
    """The first ROS domain from ``base`` whose lock no process holds, held while the block runs.

    The tests, the Dask workers and local ``sweep --backend ros`` runs all take
    these locks, so trials on one host never share a domain by accident.
    """
    for domain in range(base, highest + 1):
        fd = try_lock(domain)
        if fd is None:
            continue
        try:
            yield domain
        finally:
            os.close(fd)
        return
    raise RuntimeError(f"every ROS domain {base}..{highest} is in use on this host (their lock files in {LOCK_DIR})")


def pick_free(rng: random.Random | None = None) -> int:
    """A random id in PRIVATE_FIRST..HIGHEST whose lock no process holds now (any id if all are held)."""
    ids = list(range(PRIVATE_FIRST, HIGHEST + 1))
    (rng or random.Random()).shuffle(ids)
    for domain in ids:
        fd = try_lock(domain)
        if fd is not None:
            os.close(fd)
            return domain
    return ids[0]


if __name__ == "__main__":
    # `python -m ephem_core.domain_ids`: print a free private id (scripts/demo).
    print(pick_free())
    sys.exit(0)
