"""The learning modes' counters in the metrics, the bags and the reference-format export."""

from __future__ import annotations

import pytest
from analysis_helpers import ROOT

from ephem_analysis.metrics import COLUMNS, MetricsAccumulator
from ephem_core.messages import KnowledgeState

MODES = ROOT / "tests" / "data" / "modes.yaml"


def state(step, robot, event, **counters):
    values = {"queries_sent": 0, "responses_sent": 0, "grafted": 0, "forgotten": 0, "evicted": 0, "rejected": 0, "duplicates": 0}
    values.update(counters)
    return KnowledgeState(step=step, robot=robot, kind="I", innate_mask=0, learned_mask=0, learned_at=[-1] * 4,
                          event=event, event_colour=0, reason="", **values)


def test_metrics_sum_the_learning_counters_and_the_buffer_occupancy():
    metrics = MetricsAccumulator(["I", "I"], 200)
    metrics.knowledge_state(state(10, "robot_0", "buffer", overheard=1, buffer_mask=0b0011))
    metrics.knowledge_state(state(20, "robot_1", "graft", grafted=2, learned_direct=1, learned_passive=1))
    metrics.knowledge_state(state(30, "robot_0", "graft", grafted=1, learned_buffered=1, overheard=1,
                                  buffer_mask=0b0010))
    # An older state of robot_0 read late (same step, fewer events) does not win.
    metrics.knowledge_state(state(30, "robot_0", "buffer", overheard=1, buffer_mask=0b0011))
    rows = metrics.finish()
    last = rows[-1]
    assert {"learned_direct", "learned_buffered", "learned_passive", "borrowed", "released", "overheard",
            "buffer_dropped", "buffer_occupancy"} <= set(COLUMNS)
    assert (last["grafted"], last["learned_direct"], last["learned_buffered"], last["learned_passive"]) == (3, 1, 1, 1)
    assert last["overheard"] == 1
    assert last["buffer_occupancy"] == 1
    assert rows[0]["buffer_occupancy"] == 0


@pytest.fixture(scope="module")
def ebu_and_qra_bags(tmp_path_factory):
    from ephem_analysis.bags import BagWriter
    from ephem_bringup.engine import run_trial
    from ephem_core.config import load_experiment

    folder = tmp_path_factory.mktemp("modes")
    out = {}
    for mode in ("ebu", "eu", "qra"):
        spec = load_experiment(MODES).spec(mode, 0)
        with BagWriter(folder / spec.name, spec.to_dict(), storage="mcap") as bag:
            out[mode] = (run_trial(spec, sinks=[bag]), folder / spec.name)
    return folder, out


def test_the_counters_survive_the_bag_round_trip(ebu_and_qra_bags):
    from ephem_analysis.bags import read_bag

    _, out = ebu_and_qra_bags
    for mode, (rows, bag) in out.items():
        assert read_bag(bag).rows == rows, mode
    ebu = out["ebu"][0][-1]
    assert ebu["learned_buffered"] > 0
    assert ebu["overheard"] >= ebu["learned_buffered"]
    assert ebu["grafted"] == ebu["learned_direct"] + ebu["learned_buffered"] + ebu["learned_passive"]
    qra = out["qra"][0]
    assert qra[-1]["borrowed"] > 0
    assert qra[-1]["grafted"] == 0
    assert {r["knowledge_pct"] for r in qra} == {qra[0]["knowledge_pct"]}  # never above innate


def test_reference_format_fills_direct_buffered_and_passive(ebu_and_qra_bags):
    from ephem_analysis.reference_format import REFERENCE_MAPPING, reference_rows
    from ephem_analysis.bags import read_bag
    from ephem_analysis.reference import REFERENCE_COLUMNS

    _, out = ebu_and_qra_bags
    names = [c.strip() for c in REFERENCE_COLUMNS]
    for mode, counter, column in (("ebu", "learned_buffered", "Buf Learn Cum."),
                                  ("eu", "learned_passive", "Cum. Pass Learn")):
        result = read_bag(out[mode][1])
        rows = reference_rows(result)
        last, ours = rows[-1], result.rows[-1]
        assert last[names.index(column)] == ours[counter] > 0
        assert last[names.index("Direct Learn Cum")] == ours["learned_direct"]
    assert REFERENCE_MAPPING["Buf Learn Cum."]
    assert REFERENCE_MAPPING["Cum. Pass Learn"]


def test_bags_recorded_before_the_modes_read_with_zero_counters():
    """A KnowledgeState without the new fields (an older bag) reads with them 0."""
    from types import SimpleNamespace

    from ephem_analysis.bags.types import from_ros

    old = SimpleNamespace(step=3, robot="robot_0", kind="I", innate_mask=0, learned_mask=1,
                          learned_at=[3, -1, -1, -1], event="graft", event_colour=0, reason="",
                          queries_sent=1, responses_sent=0, grafted=1, forgotten=0, evicted=0, rejected=0,
                          duplicates=0)
    message = from_ros("ephem_interfaces/msg/KnowledgeState", old)
    assert message.grafted == 1
    assert message.learned_direct == 0
    assert message.buffer_mask == 0
