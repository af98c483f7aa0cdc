"""ROS equals inproc under each of the earlier model's rules, one at a time (docs/brain.md, config/earlier_model.yaml).

The defaults are the reference's rules (tests/ros/test_swarm.py checks them, and
all earlier rules at once with the open window). Here each rule the earlier
model changes is set alone on the demo, in a full ``swarm`` with the recorder
and two agents processes, and the bag's rows must equal the in-process run's.
Each case also checks that its rule acted in the trial, so none passes on a
trial where the option changed nothing.
"""

from __future__ import annotations

import pytest
import yaml

from ephem_analysis.bags import read_bag
from ephem_bringup.engine import run_trial
from ephem_core.config import load_experiment

from .swarm_helpers import DEMO, finish, module

# Each case: the option set on the demo, and the same trial without it. The option must change the
# in-process trial (else the case tests nothing), and the ROS trial must equal it.
OPTIONS = {
    # forgetting by subtree age against idle forgetting, with a duration that ends within the demo
    "subtree_age": ({"brain": {"forgetting": "subtree_age", "memory_duration": 300}},
                    {"brain": {"memory_duration": 300}}),
    "any_knower": ({"brain": {"answers": "any_knower"}}, {}),
    "no_pause": ({"brain": {"wait_iterations": 0, "cooldown_iterations": 0}}, {}),
    "in_view": ({"brain": {"sensing": "in_view"}}, {}),
    "smooth": ({"brain": {"motion": "smooth"}}, {}),
}


@pytest.mark.timeout(180)
@pytest.mark.parametrize("option", list(OPTIONS))
def test_ros_equals_inproc_under_one_earlier_rule(ros_domain, processes, tmp_path, option):
    with_option, without = OPTIONS[option]
    config = tmp_path / f"{option}.yaml"
    config.write_text(yaml.safe_dump({"extends": str(DEMO), "conditions": {"option": with_option, "without": without}}))
    process = processes(module("ephem_bringup.swarm", "--config", str(config), "--condition", "option",
                               "--out", str(tmp_path), "--agent-processes", "2"))
    finish(process, "swarm", 150)
    experiment = load_experiment(str(config))
    spec = experiment.spec("option", 0)
    result = read_bag(tmp_path / spec.name)
    inproc = run_trial(spec)
    assert inproc != run_trial(experiment.spec("without", 0)), f"{option} changed nothing in the demo"
    assert result.rows == inproc
    assert result.clean, result.verdict
