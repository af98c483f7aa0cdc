"""200 robot nodes on the ROS backend, in two agents processes, equal inproc (issue 14; short)."""

from __future__ import annotations

import pytest

from ephem_analysis.bags import iter_messages, read_bag
from ephem_bringup.engine import run_trial
from ephem_core.config import load_experiment

from .swarm_helpers import ROOT, finish, module

TWO_HUNDRED = str(ROOT / "tests" / "data" / "two_hundred_robots.yaml")


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_two_hundred_robots_equal_inproc(ros_domain, processes, tmp_path):
    spec = load_experiment(TWO_HUNDRED).spec("N200", 0)
    assert len(spec.kinds) == 200
    process = processes(module("ephem_bringup.swarm", "--config", TWO_HUNDRED, "--out", str(tmp_path),
                               "--agent-processes", "2", "--command-timeout", "120"))
    finish(process, "swarm", 560)
    bag = tmp_path / spec.name
    inproc = run_trial(spec)
    assert [row["iteration"] for row in inproc] == [0, 100, 200]
    assert read_bag(bag).rows == inproc
    assert "command timeouts" not in (tmp_path / "world.log").read_text()  # a deterministic run
    queries = sum(1 for _ in iter_messages(bag, {"/knowledge/query"}))
    assert queries > 0
    assert inproc[-1]["responses_sent"] > 0  # knowledge moved between the nodes
