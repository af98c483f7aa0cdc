"""A Fast DDS discovery server for one trial: ``swarm --discovery-server``.

With simple discovery every DDS participant announces itself to every other
(multicast, then unicast to each), and every endpoint's announcement goes to
every participant: start-up traffic grows with the square of the number of
processes and endpoints. With a discovery server (Fast DDS's, the
``fast-discovery-server`` binary that ships in the ROS 2 wheels, also run as
``fastdds discovery``), each participant talks only to the server, which
hands it the endpoints it has to match. ``ROS_DISCOVERY_SERVER=host:port``
in a process's environment makes it a client of that server.

A client knows only the endpoints it matches, not the whole graph; the
batch transport needs no more (docs/lockstep.md). The per-robot transport's
world counts the knowledge topics' subscribers from the graph, so it runs
as a super client (``ROS_SUPER_CLIENT=TRUE``), which is told everything.
"""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

from ephem_core.errors import EphemError

START_TIMEOUT = 20.0  # s for the server to say it runs


def server_program() -> list[str]:
    """The discovery server's command: the binary beside this Python, or on PATH."""
    beside = Path(sys.executable).parent / "fast-discovery-server"
    if beside.is_file():
        return [str(beside)]
    for name, extra in (("fast-discovery-server", []), ("fastdds", ["discovery"])):
        found = shutil.which(name)
        if found:
            return [found, *extra]
    raise EphemError("--discovery-server: no fast-discovery-server or fastdds program found (Fast DDS tools)")


class DiscoveryServer:
    """The server on ``address`` and a free UDP port, from :meth:`start` to :meth:`stop`; ``environment`` is
    what every process of the trial needs to use it."""

    def __init__(self, address: str, log: Path):
        self.address = address
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.bind((address, 0))
            self.port = int(probe.getsockname()[1])
        self.log = log
        self.process: subprocess.Popen[bytes] | None = None

    @property
    def environment(self) -> dict[str, str]:
        return {"ROS_DISCOVERY_SERVER": f"{self.address}:{self.port}"}

    def start(self) -> DiscoveryServer:
        command = [*server_program(), "-i", "0", "-l", self.address, "-p", str(self.port)]
        with open(self.log, "w") as handle:
            self.process = subprocess.Popen(command, stdout=handle, stderr=subprocess.STDOUT,
                                            stdin=subprocess.DEVNULL)
        deadline = time.monotonic() + START_TIMEOUT
        while "Server is running" not in self.log.read_text(errors="replace"):
            if self.process.poll() is not None or time.monotonic() > deadline:
                self.stop()
                raise EphemError(f"--discovery-server: the server did not start (log: {self.log})")
            time.sleep(0.05)
        return self

    def stop(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
