"""An agents process's log says which robots it ran, on which domain, how each ended and what it refused."""

from __future__ import annotations

from pathlib import Path

from ephem_agent.robot_log import _ranges, robot_end_line, robots_start_line
from ephem_core.config import load_experiment

ROOT = Path(__file__).resolve().parents[1]


def test_the_start_line_names_the_robots_trial_and_domain():
    spec = load_experiment(ROOT / "config" / "demo.yaml").spec(None, 1, 300)
    line = robots_start_line(spec, [0, 1, 2, 8, 9], "42")
    assert line == ("[agents] starting robots 0-2,8-9 (5: 3 I, 2 M) of demo_trial01, 300 iterations, "
                    "on ROS_DOMAIN_ID 42")
    assert robots_start_line(spec, [4], None).endswith("on ROS_DOMAIN_ID 0 (unset)")
    assert _ranges([5, 1, 3, 2]) == "1-3,5"


def test_the_end_line_says_when_and_what_was_refused():
    counts = {"queries_sent": 4, "responses_sent": 1, "grafted": 2, "forgotten": 0, "evicted": 0, "rejected": 3}
    line = robot_end_line("robot_3", counts, 2000)
    assert line.startswith("[agents] robot_3 stopped at the end of the trial (step 2000): 4 queries sent")
    assert line.endswith("; 3 refused (the reasons: its reject states in the bag)")
    early = robot_end_line("robot_3", dict(counts, rejected=0), None)
    assert "before the end of the trial" in early
    assert early.endswith("nothing refused")
