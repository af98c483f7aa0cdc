"""A trial started by hand whose processes hold different trial keys, or one without any (issue 27, 6).

Before, the world said only "robots did not connect within 40 s", and nothing named the key. Now
every start-up failure line names what this process heard: messages signed with another trial key,
or messages without one. On the real graph: a world and an agents process with different keys.
"""

from __future__ import annotations

import re

import pytest

from ephem_core.trial_key import KEY_ENV, key_text, new_key

from .helpers import DEMO, module, start, trial_args

pytestmark = pytest.mark.ros

START = 6  # s the world waits for its robots: they never connect, whatever the machine's speed


@pytest.mark.parametrize(("agents_key", "heard"), [("other", "signed with another trial key"),
                                                   ("none", "without a trial key")])
def test_processes_with_different_keys_say_so(ros_domain, processes, agents_key, heard):
    world_env = dict(ros_domain.env, **{KEY_ENV: key_text(new_key())})
    agents_env = {k: v for k, v in ros_domain.env.items() if k != KEY_ENV}
    if agents_key == "other":
        agents_env[KEY_ENV] = key_text(new_key())
    common = trial_args(DEMO, "demo", 50)
    agents = start(processes, module("ephem_agent.agents_main", *common, "--robots", "0-9", "--world-timeout", "60"),
                   env=agents_env)
    agents.wait_for("starting robots", 60)
    world = start(processes, module("ephem_world.world_main", *common, "--start-timeout", str(START)), env=world_env)
    text = world.finish("world", 60 + START, codes=(1,))
    line = next(line for line in text.splitlines() if "robots did not connect" in line)
    found = re.search(rf"another trial key is in use on this domain \((\d+) message\(s\) {heard}\): every process "
                      rf"of one trial needs the same \${KEY_ENV}", line)
    assert found and int(found[1]) > 0, line
    agents.finish("agents", 30, codes=(1,))
    assert "left without announcing the end of the trial" in agents.all()
