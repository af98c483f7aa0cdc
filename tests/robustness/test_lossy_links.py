"""Lossy links (issue 8): with 30 % of the knowledge messages lost and 10 % delayed, ROS equals inproc."""

from __future__ import annotations

import pytest

from ephem_analysis.bags import iter_messages, read_bag

from .helpers import ROOT, inproc, module, start

EARLIER = ROOT / "config" / "earlier_model.yaml"

LOSSY = """\
# The earlier (open-window) model, where a lost answer leaves the query open to be announced again, on
# the demo's 10 m arena and team.
extends: {earlier}
world: {{arena_width: 10.0, arena_height: 10.0, zone_size: 2.0, target_counts: [8, 8, 8, 8]}}
trial: {{iterations: 2000, robots: {{I: 8, M: 2}}}}
conditions:
  clean: {{}}
  lossy: {{brain: {{link_loss: 0.3, link_delay: 0.1, link_max_delay: 50}}}}
"""


@pytest.mark.timeout(150)
def test_lossy_link_ros_equals_inproc_and_queries_retry(ros_domain, processes, tmp_path):
    config = tmp_path / "lossy.yaml"
    config.write_text(LOSSY.format(earlier=EARLIER))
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
    # Lost answers: the query stays open, is announced again and another knower answers it,
    # so it takes more responses per graft than without loss.
    lossy, clean = lossy_rows[-1], clean_rows[-1]
    assert lossy["responses_sent"] / lossy["grafted"] > clean["responses_sent"] / clean["grafted"]
    queries = [m for _, _, m in iter_messages(bag, {"/knowledge/query"})]
    announced: dict[tuple[str, int], int] = {}
    for q in queries:
        announced[(q.asker, q.query_id)] = announced.get((q.asker, q.query_id), 0) + 1
    assert len(announced) == lossy["queries_sent"]
    assert max(announced.values()) > 1
    print(f"\nLOSSY: loss 0.3, delay 0.1: queries {lossy['queries_sent']} (clean {clean['queries_sent']}), "
          f"responses {lossy['responses_sent']} (clean {clean['responses_sent']}), grafts {lossy['grafted']} "
          f"(clean {clean['grafted']}), Knowledge% {lossy['knowledge_pct']:.1f} (clean "
          f"{clean['knowledge_pct']:.1f}); ROS rows == inproc rows ({len(rows)} rows)")
