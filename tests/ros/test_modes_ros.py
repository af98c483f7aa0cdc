"""ROS = inproc for every learning mode: one short trial each, compared row for row."""

from __future__ import annotations

import pytest

from ephem_analysis.bags import read_bag
from ephem_bringup.engine import run_trial
from ephem_core.config import load_experiment

from .swarm_helpers import ROOT, finish, module

MODES_CONFIG = str(ROOT / "tests" / "data" / "modes.yaml")
# The counter each mode's own rule moves (checked > 0, so the comparison covers the rule).
OWN_COUNTER = {"none": None, "qra": "borrowed", "qru": "learned_direct", "eu": "learned_passive",
               "ebu": "learned_buffered"}


@pytest.mark.timeout(150)
@pytest.mark.parametrize("mode", list(OWN_COUNTER))
def test_ros_equals_inproc_for_each_learning_mode(mode, ros_domain, processes, tmp_path):
    process = processes(module("ephem_bringup.swarm", "--config", MODES_CONFIG, "--condition", mode,
                               "--out", str(tmp_path)))
    finish(process, "swarm", 120)
    spec = load_experiment(MODES_CONFIG).spec(mode, 0)
    assert spec.brain.learning_mode == mode
    from_ros = read_bag(tmp_path / spec.name).rows
    inproc = run_trial(spec)
    assert from_ros == inproc
    last = inproc[-1]
    if OWN_COUNTER[mode] is None:
        assert last["queries_sent"] == last["responses_sent"] == 0
    else:
        assert last[OWN_COUNTER[mode]] > 0
