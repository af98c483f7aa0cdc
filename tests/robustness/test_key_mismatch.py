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


def mismatch_note(heard: str) -> str:
    return (rf"another trial key is in use on this domain \((\d+) message\(s\) {heard}\): every process "
            rf"of one trial needs the same \${KEY_ENV}")


@pytest.mark.parametrize("agents_key", ["other", "none"])
def test_processes_with_different_keys_say_so(ros_domain, processes, agents_key):
    """Another key: the agents refuse the world's configuration by its code and never join; they say so
    when the world leaves. No key: the agents check nothing and join; the world refuses their hellos
    and says so."""
    world_env = dict(ros_domain.env, **{KEY_ENV: key_text(new_key())})
    agents_env = {k: v for k, v in ros_domain.env.items() if k != KEY_ENV}
    if agents_key == "other":
        agents_env[KEY_ENV] = key_text(new_key())
    common = trial_args(DEMO, "demo", 50)
    agents = start(processes, module("ephem_agent.agents_main", *common, "--robots", "0-9", "--world-timeout", "60"),
                   env=agents_env)
    agents.wait_for("starting robots", 60)
    world = start(processes, module("ephem_world.world_main", *common, "--start-timeout", str(START)), env=world_env)
    world_text = world.finish("world", 60 + START, codes=(1,))
    agents_text = agents.finish("agents", 30, codes=(1,))
    world_line = next(line for line in world_text.splitlines() if "robots did not connect" in line)
    agents_line = next(line for line in agents_text.splitlines() if "left without announcing the end" in line)
    line = agents_line if agents_key == "other" else world_line
    heard = "signed with another trial key" if agents_key == "other" else "without a trial key"
    found = re.search(mismatch_note(heard), line)
    assert found, (world_line, agents_line)
    assert int(found[1]) > 0
