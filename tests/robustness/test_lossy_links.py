"""Lossy links (issue 8): with 30 % of the knowledge messages lost and 10 % delayed, ROS equals inproc."""

from __future__ import annotations

import pytest

from ephem_analysis.bags import iter_messages, read_bag

from .helpers import DEMO, inproc, module, start

LOSSY = """\
extends: {demo}
conditions:
  clean: {{}}
  lossy: {{brain: {{link_loss: 0.3, link_delay: 0.1, link_max_delay: 50}}}}
"""


@pytest.mark.timeout(150)
def test_lossy_link_ros_equals_inproc_and_queries_retry(ros_domain, processes, tmp_path):
    config = tmp_path / "lossy.yaml"
    config.write_text(LOSSY.format(demo=DEMO))
    spec, lossy_rows, _ = inproc(config, "lossy")
    _, clean_rows, _ = inproc(config, "clean")
    out = tmp_path / "run"
    swarm = start(processes, module("ephem_bringup.swarm", "--config", config, "--condition", "lossy", "--out", out,
                                    "--agent-processes", "2"))
    swarm.finish("swarm", 130)
    bag = out / spec.name
    rows = read_bag(bag).rows
    # Deterministic per seed in both backends: identical metrics, step for step.
    assert rows == lossy_rows
    # The barrier never waited for a lost message (the loss is inside the brain, after delivery).
    logs = "".join((out / name).read_text() for name in ("agents0.log", "agents1.log"))
    assert "going on without the rest" not in logs
    # Lost answers: queries time out and are asked again; more queries than without loss.
    assert lossy_rows[-1]["queries_sent"] > clean_rows[-1]["queries_sent"]
    queries = [m for _, _, m in iter_messages(bag, {"/knowledge/query"})]
    timeout = spec.brain.query_timeout
    asked: dict[tuple[str, int], list[int]] = {}
    for q in queries:
        asked.setdefault((q.asker, q.colour), []).append(q.step)
    retried = [key for key, steps in asked.items() if any(b - a >= timeout for a, b in zip(steps, steps[1:]))]
    assert retried, asked
    print(f"\nLOSSY: loss 0.3, delay 0.1: queries {lossy_rows[-1]['queries_sent']} (clean "
          f"{clean_rows[-1]['queries_sent']}), grafts {lossy_rows[-1]['grafted']} (clean "
          f"{clean_rows[-1]['grafted']}), Knowledge% {lossy_rows[-1]['knowledge_pct']:.1f} (clean "
          f"{clean_rows[-1]['knowledge_pct']:.1f}); {len(retried)} (robot, colour) pairs asked again after a "
          f"timeout; ROS rows == inproc rows ({len(rows)} rows)")
