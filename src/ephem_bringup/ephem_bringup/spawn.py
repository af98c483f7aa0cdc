"""Start a trial's child processes so that they stop when their launcher dies, even by SIGKILL (Linux).

Each child asks the kernel for a SIGINT when its parent dies
(``PR_SET_PDEATHSIG``; a recorder then still finalises its bag). The kernel
means the parent *thread*: a child forked by a thread that ends (a Dask
worker's task thread, ``sweep``) would be stopped with it. So children are
forked by the main thread when it is the caller, and otherwise by one
spawner thread that lives as long as the process. The ``preexec_fn`` makes
one C call, looked up before any fork: nothing in the child between fork
and exec takes a lock another thread may hold.
"""

from __future__ import annotations

import queue
import signal
import subprocess
import threading
from collections.abc import Callable
from typing import Any

__all__ = ["popen"]

PR_SET_PDEATHSIG = 1


def _load_prctl() -> Callable[[], None] | None:
    try:
        import ctypes

        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):  # not Linux: children outlive a killed launcher
        return None
    sigint = int(signal.SIGINT)
    return lambda: prctl(PR_SET_PDEATHSIG, sigint)


_STOP_WITH_PARENT = _load_prctl()
_requests: queue.Queue[tuple[list[str], dict[str, Any], queue.Queue[subprocess.Popen[Any] | BaseException]]] = queue.Queue()
_spawner: list[threading.Thread] = []
_lock = threading.Lock()


def _fork(args: list[str], kwargs: dict[str, Any]) -> subprocess.Popen[Any]:
    return subprocess.Popen(args, preexec_fn=_STOP_WITH_PARENT, **kwargs)


def _serve() -> None:
    while True:
        args, kwargs, reply = _requests.get()
        try:
            reply.put(_fork(args, kwargs))
        except BaseException as error:  # noqa: BLE001  handed to the caller, raised there
            reply.put(error)


def popen(args: list[str], **kwargs: Any) -> subprocess.Popen[Any]:
    """``subprocess.Popen(args, **kwargs)``, forked by a thread that lives as long as this process."""
    if threading.current_thread() is threading.main_thread():
        return _fork(args, kwargs)
    with _lock:
        if not _spawner:
            _spawner.append(threading.Thread(target=_serve, name="ephem-spawner", daemon=True))
            _spawner[0].start()
    reply: queue.Queue[subprocess.Popen[Any] | BaseException] = queue.Queue()
    _requests.put((args, kwargs, reply))
    result = reply.get()
    if isinstance(result, BaseException):
        raise result
    return result
