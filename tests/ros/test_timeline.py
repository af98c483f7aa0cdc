"""The step timeline (ephem_core.ros.timeline) and its reader, bench/step_timeline.py."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from tests.ros.swarm_helpers import DEMO, ROOT, finish, module

sys.path.insert(0, str(ROOT / "bench"))
import step_timeline  # noqa: E402  (a bench script, imported by path)

MS = 1_000_000  # ns


def marks_of(events: list[tuple[str, float]]) -> dict[str, list[int]]:
    marks: dict[str, list[int]] = {}
    for name, ms in events:
        marks.setdefault(name, []).append(int(ms * MS))
    return marks


@pytest.mark.subprocess
def test_marks_are_kept_only_when_asked_for(tmp_path):
    code = "from ephem_core.ros import timeline; timeline.mark('a'); timeline.mark('b'); print(timeline.enabled())"
    env = {k: v for k, v in os.environ.items() if k != "EPHEM_TIMELINE"}
    off = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert off.stdout.strip() == "False"
    on = subprocess.run([sys.executable, "-c", code], env={**env, "EPHEM_TIMELINE": str(tmp_path / "t")},
                        capture_output=True, text=True, check=True)
    assert on.stdout.strip() == "True"
    (written,) = (tmp_path / "t").glob("*.json")
    data = json.loads(written.read_text())
    marks = data["marks"]
    assert [name for name, _ in marks] == ["a", "b"]
    assert marks[0][1] <= marks[1][1]
    assert data["process"] == "-c"  # sys.argv[0] of `python -c`; the entry module's name otherwise
    assert len(data["cpu"]) >= 2
    assert data["cpu"][-1][1] >= data["cpu"][0][1] > 0  # sampled at start and exit


def test_segments_add_up_to_the_cycle():
    # Two steps of one agents process; step 0 sends a knowledge message (0.5 ms to publish) that two
    # robot nodes get after the commands; the world's publish call outlasts the agents' take.
    world = marks_of([("world.observations", 0), ("world.observed", 1.5), ("world.commands", 4),
                      ("world.observations", 5), ("world.observed", 5.2), ("world.commands", 8),
                      ("world.observations", 9), ("world.observed", 9.1)])
    agents = marks_of([("agents.observations", 1), ("knowledge.publish", 2), ("knowledge.published", 2.5),
                       ("agents.commands", 3), ("agents.commanded", 4.5),
                       ("knowledge.delivery", 4.6), ("knowledge.delivery", 4.8),
                       ("agents.observations", 6), ("agents.commands", 7), ("agents.commanded", 7.2),
                       ("agents.observations", 10)])
    rows = step_timeline.steps(world, [agents])
    assert len(rows) == 2
    first, second = rows
    assert first["to the agents"] == pytest.approx(1.0)
    assert first["agents: decode + brains"] == pytest.approx(1.5)  # 2 ms, of which 0.5 ms publishing
    assert first["agents: knowledge publish"] == pytest.approx(0.5)
    assert first["to the world"] == pytest.approx(1.0)
    assert first["world: apply + sense"] == pytest.approx(1.0)
    assert first["cycle"] == pytest.approx(5.0)
    assert first["world's publish call"] == pytest.approx(1.5)
    assert first["agents' publish call"] == pytest.approx(1.5)
    assert (first["deliveries"], first["publishes"], first["quiet"]) == (2, 1, 0)
    assert second["cycle"] == pytest.approx(4.0)
    assert (second["deliveries"], second["publishes"], second["quiet"]) == (0, 0, 0)  # the step after one


def test_a_step_without_an_agents_process_s_commands_is_left_out():
    world = marks_of([("world.observations", 0), ("world.observed", 0.1), ("world.commands", 3),
                      ("world.observations", 4), ("world.observed", 4.1)])
    late = marks_of([("agents.observations", 1), ("agents.commands", 2), ("agents.commanded", 2.1)])
    absent = marks_of([("agents.observations", 1)])  # stepped nothing: no command of this step
    assert len(step_timeline.steps(world, [late])) == 1
    assert step_timeline.steps(world, [late, absent]) == []


def test_a_ros_trial_leaves_the_marks_of_every_process(ros_domain, processes, tmp_path):
    folder = tmp_path / "timeline"
    env = {**ros_domain.env, "EPHEM_TIMELINE": str(folder)}
    process = processes(module("ephem_bringup.swarm", "--config", DEMO, "--condition", "demo", "--iterations", "60",
                               "--out", str(tmp_path / "run")), env=env)
    finish(process, "swarm", 120)
    world, agents, timelines = step_timeline.load(folder)
    assert len(world["world.observations"]) == 60
    assert len(agents) == 1
    rows = step_timeline.steps(world, agents)
    assert len(rows) >= 50
    assert all(row["cycle"] > 0 for row in rows)
    cpu = step_timeline.cpu_per_step(world, timelines)
    assert {"world_main", "agents_main", "record_main"} <= set(cpu)
    assert all(ms > 0 for ms in cpu.values())
