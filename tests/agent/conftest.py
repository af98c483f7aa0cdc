"""Shared fixtures of the brain tests.

The suite runs with ``PYTHONPATH=src/ephem_agent``; the path is also added
here so that a bare ``pytest tests/agent`` from the workspace root works.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

_SRC = Path(__file__).resolve().parents[2] / "src" / "ephem_agent"
if str(_SRC) not in sys.path:
    sys.path.insert(0, str(_SRC))

from agent_helpers import make_brain  # noqa: E402


@pytest.fixture
def brains():
    """A factory of brains that are closed (blackboard released) after the test."""
    made = []

    def factory(*args, **kwargs):
        brain = make_brain(*args, **kwargs)
        made.append(brain)
        return brain

    yield factory
    for brain in made:
        brain.close()
