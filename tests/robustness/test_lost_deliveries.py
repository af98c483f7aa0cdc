"""Lost knowledge deliveries are repaired: a trial whose robots lose some of what they hear equals inproc.

A robot's knowledge readers are best-effort (ephem_core.ros.qos); a lost
delivery leaves a robot short of an announced message, the world stands
still, and every robot sends its last messages again (ephem_agent.resend)
until the robot has them. ``EPHEM_DROP_KNOWLEDGE`` makes every robot node
drop that fraction of its deliveries, copies included, as a lossy network
would: the results must not change, and no copy may count as a refusal.
"""

from __future__ import annotations

import pytest

from ephem_agent.resend import DROP_ENV, drop_fraction
from ephem_analysis.bags import read_bag
from ephem_bringup.engine import run_trial
from ephem_core.config import load_experiment
from ephem_core.errors import ConfigError
from tests.ros.swarm_helpers import DEMO, finish, module

ITERATIONS = 800


@pytest.mark.timeout(240)
@pytest.mark.parametrize("transport", ["batch", "per-robot"])
def test_a_trial_that_loses_deliveries_equals_inproc(ros_domain, processes, tmp_path, monkeypatch, transport):
    monkeypatch.setenv(DROP_ENV, "0.02")
    swarm = processes(module("ephem_bringup.swarm", "--config", DEMO, "--condition", "demo", "--out", str(tmp_path),
                             "--iterations", str(ITERATIONS), "--agent-processes", "2", "--transport", transport))
    finish(swarm, "swarm", 200)
    spec = load_experiment(DEMO).spec("demo", 0, ITERATIONS)
    result = read_bag(tmp_path / spec.name)
    inproc = run_trial(spec)
    assert inproc[-1]["grafted"] > 0  # knowledge was exchanged
    assert result.rows == inproc
    assert result.clean, result.verdict  # no copy was refused, no barrier timed out
    logs = "".join(path.read_text() for path in tmp_path.glob("agents*.log"))
    assert "knowledge messages sent again" in logs  # deliveries were lost, and repaired
    assert "going on without the rest" not in logs


@pytest.mark.parametrize("text", ["x", "1", "-0.1", "nan"])
def test_a_bad_drop_fraction_is_named(monkeypatch, text):
    monkeypatch.setenv(DROP_ENV, text)
    with pytest.raises(ConfigError, match=DROP_ENV):
        drop_fraction()


def test_no_drop_fraction_means_none(monkeypatch):
    monkeypatch.delenv(DROP_ENV, raising=False)
    assert drop_fraction() == 0.0
    monkeypatch.setenv(DROP_ENV, "0.25")
    assert drop_fraction() == 0.25
