"""Fixtures of the bag and analysis tests: short inproc trials written to bags.

The trials use ``config/demo.yaml`` (10 robots) cut to a few hundred
iterations, so the whole directory runs in seconds.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from analysis_helpers import DEMO, ITERATIONS, STUDY_LIKE, Capture


@pytest.fixture(scope="session")
def demo_spec():
    from ephem_core.config import load_experiment

    return load_experiment(DEMO).spec("demo", 0, ITERATIONS)


@pytest.fixture(scope="session")
def demo_bags(tmp_path_factory, demo_spec):
    """One trial run once, written to an mcap and a sqlite3 bag; (live rows, captured messages, bags)."""
    from ephem_analysis.bags import BagWriter
    from ephem_bringup.engine import run_trial

    folder = tmp_path_factory.mktemp("bags")
    capture = Capture()
    bags = {storage: folder / f"demo_{storage}" for storage in ("mcap", "sqlite3")}
    with BagWriter(bags["mcap"], demo_spec.to_dict(), storage="mcap", flush_every_steps=100) as mcap, \
            BagWriter(bags["sqlite3"], demo_spec.to_dict(), storage="sqlite3") as db:
        rows = run_trial(demo_spec, sinks=[capture, mcap, db])
    return rows, capture.messages, bags


@pytest.fixture(scope="session")
def study_like(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("config") / "study_like.yaml"
    path.write_text(STUDY_LIKE.format(demo=DEMO), encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def study_run(tmp_path_factory, study_like) -> Path:
    """A sweep of the study-like experiment (4 conditions x 2 trials x 300 iterations), not analysed."""
    import io

    from ephem_bringup.sweep import run_sweep

    run_dir = tmp_path_factory.mktemp("run") / "run"
    outcomes = run_sweep(study_like, run_dir, stream=io.StringIO())
    assert [o for o in outcomes if not o.ok] == []
    return run_dir
