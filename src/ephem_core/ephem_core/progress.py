"""Progress with an ETA, for every command that works for a while: ``sweep``, ``swarm``, ``analyze``.

The ETA assumes the rest goes at the rate so far (done / elapsed), which is
what a user can check against the clock.
"""

from __future__ import annotations

import math
import re
import sys
import time
from collections.abc import Callable

__all__ = ["Eta", "clock", "stderr_progress", "with_eta"]


def clock(seconds: float) -> str:
    """``h:mm:ss``."""
    seconds = max(0, int(seconds)) if math.isfinite(seconds) else 0
    return f"{seconds // 3600}:{seconds % 3600 // 60:02d}:{seconds % 60:02d}"


class Eta:
    """Elapsed time and ETA of ``total`` units of work started when this object was made."""

    def __init__(self, total: float, now: Callable[[], float] = time.monotonic):
        self.total, self.now = total, now
        self.start = now()

    def elapsed(self) -> float:
        return self.now() - self.start

    def remaining(self, done: float) -> float:
        """Seconds still to go at the rate so far (NaN before any progress)."""
        elapsed = self.elapsed()
        if done <= 0 or elapsed <= 0:
            return math.nan
        return max(0.0, (self.total - done) * elapsed / done)

    def text(self, done: float) -> str:
        """``elapsed 0:00:12, ETA 0:01:03`` (no ETA before any progress, or once done)."""
        words = f"elapsed {clock(self.elapsed())}"
        left = self.remaining(done)
        if math.isfinite(left) and done < self.total:
            words += f", ETA {clock(left)}"
        return words


def stderr_progress(program: str, what: str, every: float = 2.0) -> Callable[[int, int], None]:
    """A ``(done, total)`` callback printing ``[program] what 3/10, elapsed ..., ETA ...`` every ``every`` s."""
    state: dict[str, Eta | float | None] = {"eta": None, "last": 0.0}

    def report(done: int, total: int) -> None:
        eta = state["eta"]
        if not isinstance(eta, Eta) or eta.total != total:
            eta = state["eta"] = Eta(total)
        now = time.monotonic()
        last = state["last"]
        if done == total or now - (last if isinstance(last, float) else 0.0) >= every:
            state["last"] = now
            print(f"[{program}] {what} {done}/{total}, {eta.text(done)}", file=sys.stderr, flush=True)

    return report


_WORLD_PROGRESS = re.compile(r"progress (\d+)/(\d+) (\d+(?:\.\d+)?) it/s")


def with_eta(line: str) -> str:
    """The world's ``progress 1000/20000 350 it/s`` line with the ETA at that rate (others as they are)."""
    match = _WORLD_PROGRESS.match(line)
    if not match:
        return line
    done, total, rate = int(match.group(1)), int(match.group(2)), float(match.group(3))
    if rate <= 0 or done >= total:
        return line
    return f"{line}, ETA {clock((total - done) / rate)}"
