"""Helpers of the bag and analysis tests (a module of its own: `conftest` names clash across folders)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SRC = [str(ROOT / "src" / p) for p in ("ephem_agent", "ephem_world", "ephem_analysis")]
for _path in SRC:
    if _path not in sys.path:
        sys.path.append(_path)

DEMO = ROOT / "config" / "demo.yaml"
ITERATIONS = 600


def child_env() -> dict[str, str]:
    """Environment for a child Python that imports ephem from the sources."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([*SRC, env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["PYTHONUNBUFFERED"] = "1"
    return env


class Capture:
    """A trial sink that keeps every message."""

    def __init__(self) -> None:
        self.messages: list[tuple[str, int, object]] = []

    def write(self, topic: str, step: int, message: object) -> None:
        self.messages.append((topic, step, message))


STUDY_LIKE = """\
# conditions named like the study's, on the small demo arena
extends: {demo}
trial: {{iterations: 300, trials: 2}}
conditions:
  T1K:  {{brain: {{memory_duration: 100}}}}
  T20K: {{brain: {{memory_duration: 20000}}}}
  BL:   {{trial: {{robots: {{I: 0, M: 10}}}}}}
  NL:   {{brain: {{learning_mode: none}}}}
"""
