"""A sweep's progress on stderr: trials and steps done, rate and ETA, and one line per finished trial."""

from __future__ import annotations

import sys
import time
from typing import Any

from ephem_core.progress import clock as _clock

from ephem_bringup.sweep.jobs import TrialOutcome


def trial_line(outcome: TrialOutcome) -> str:
    """``[sweep] T1K trial 3: 12.4 s, 45 targets, Knowledge% 31.5`` (or why it failed)."""
    head = f"[sweep] {outcome.condition} trial {outcome.trial}: {outcome.seconds:.1f} s"
    if not outcome.ok:
        return f"{head}, FAILED {outcome.message}"
    figures = []
    if outcome.targets is not None:
        figures.append(f"{outcome.targets} targets")
    if outcome.knowledge_pct is not None:
        figures.append(f"Knowledge% {outcome.knowledge_pct:.1f}")
    where = f" ({outcome.where})" if outcome.where else ""
    return ", ".join([head, *figures]) + where


class Progress:
    """Trials and steps done, rate and ETA, on one stderr line (redrawn on a terminal).

    Each finished trial also gets a line of its own (:func:`trial_line`), so
    a log file, where the status line is printed only every 15 s, still
    says how every trial went.
    """

    def __init__(self, total_trials: int, total_steps: int, skipped: int, stream: Any = None):
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.total_trials, self.total_steps, self.skipped = total_trials, total_steps, skipped
        self.done_trials = self.failed = 0
        self.done_steps = 0
        self.running: dict[str, int] = {}
        self.start = time.monotonic()
        self.last_print = 0.0
        self.shown_since_finish = False  # the status line is in the log after the last finished trial

    def step(self, name: str, done: int, total: int) -> None:
        """A running trial (on any worker) has done ``done`` of its ``total`` steps."""
        if done < total:
            self.running[name] = done
        self.show()

    def finished(self, outcome: TrialOutcome, planned_steps: int) -> None:
        """A trial ended; ``planned_steps`` is what it counted for in the total."""
        self.running.pop(outcome.name, None)
        self.done_trials += 1
        self.done_steps += planned_steps
        if not outcome.ok:
            self.failed += 1
        self.shown_since_finish = False
        if self.tty:
            self.say(trial_line(outcome))
            self.show(force=True)
        else:
            self.say(f"{trial_line(outcome)} [{self.done_trials}/{self.total_trials} trials]")

    def retrying(self, name: str) -> None:
        """A trial's worker was lost: its steps so far no longer count."""
        self.running.pop(name, None)

    def line(self) -> str:
        elapsed = time.monotonic() - self.start
        steps = self.done_steps + sum(self.running.values())
        fraction = steps / self.total_steps if self.total_steps else 1.0
        rate = steps / elapsed if elapsed > 0 else 0.0
        eta = (self.total_steps - steps) / rate if rate > 0 else float("nan")
        text = (f"[sweep] {self.done_trials}/{self.total_trials} trials"
                f"{f' ({self.failed} failed)' if self.failed else ''}"
                f"{f', {self.skipped} already done' if self.skipped else ''}, "
                f"{100 * fraction:.1f} % of steps, {rate:,.0f} steps/s, elapsed {_clock(elapsed)}")
        if rate > 0 and steps < self.total_steps:
            text += f", ETA {_clock(eta)}"
        return text

    def show(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and (now - self.last_print < (0.5 if self.tty else 15.0)
                          or not (self.done_trials or any(self.running.values()))):
            return
        self.last_print = now
        self.shown_since_finish = True
        if self.tty:
            self.stream.write("\r\033[K" + self.line())
        else:
            self.stream.write(self.line() + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the status line (on a terminal), or print it a last time (in a log)."""
        if self.tty:
            self.stream.write("\n")
        elif self.done_trials and not self.shown_since_finish:
            self.stream.write(self.line() + "\n")
        self.stream.flush()

    def say(self, text: str) -> None:
        if self.tty:
            self.stream.write("\r\033[K")
        self.stream.write(text + "\n")
        self.stream.flush()
