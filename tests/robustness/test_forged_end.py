"""A forged end of the trial on /world/status (issue 27, 3 and 4).

Before, a node named ``world`` announcing the end made agents and recorder exit while the genuine world
went on alone, and any keyless publisher there made the genuine end ignored. The announcement is now a
signed ``TrialStatus``: with the trial's key a forgery is refused by its code and counted, and the trial
ends on time, equal to inproc, marked perturbed (a foreign node published there, which is true).
"""

from __future__ import annotations

import sys

import pytest

from ephem_analysis.bags import read_bag
from ephem_core.integrity import trial_end_text
from ephem_core.trial_key import KEY_ENV, key_text, new_key

from .helpers import DEMO, finish_trial, inproc, start, start_trial, without

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ITERATIONS = 300
FORGER = """
import sys
import rclpy
from ephem_core.ros import qos
from ephem_interfaces.msg import TrialStatus
rclpy.init()
node = rclpy.create_node("world")  # the genuine world's name; it holds no key
publisher = node.create_publisher(TrialStatus, "/world/status", qos.LATCHED)
publisher.publish(TrialStatus(data=sys.argv[1]))
print("forged end published", flush=True)
rclpy.spin(node)  # latched: stays on the graph, offering the forgery to every reader, until the test stops it
"""


@pytest.mark.timeout(240)
def test_a_forged_end_changes_nothing_and_is_counted(ros_domain, processes, tmp_path):
    spec, clean_rows, _ = inproc(DEMO, "demo", ITERATIONS)
    keyless = {name: value for name, value in ros_domain.env.items() if name != KEY_ENV}
    forger = start(processes, [sys.executable, "-c", FORGER, trial_end_text(1, 0, ITERATIONS)], env=keyless)
    forger.wait_for("forged end published", 60)
    bag = tmp_path / "bag"
    trial = start_trial(processes, DEMO, "demo", bag, ["0-4", "5-9"], ITERATIONS,
                        env=dict(keyless, **{KEY_ENV: key_text(new_key())}))
    finish_trial(trial, 180)  # every process of the trial exits 0: none took the forgery for the end
    assert f"finished {ITERATIONS} iterations" in trial.world.all()
    for agents in trial.agents:
        assert "ignored a message on world/status: transport: bad or missing authentication code" in agents.all()
    result = read_bag(bag)
    assert result.complete, result.verdict
    assert without(result.rows) == without(clean_rows)
    reasons = " | ".join(result.verdict.reasons)
    assert result.verdict.status == "perturbed", reasons
    assert "a second publisher named on /world/status" in reasons, reasons
