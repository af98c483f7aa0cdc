"""The inproc engine: a whole study trial, determinism, and the lockstep bus rules."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from ephem_core.messages import KnowledgeQuery
from ephem_bringup.engine import run_trial
from ephem_core.config import load_experiment

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "config" / "study.yaml"
DEMO = ROOT / "config" / "demo.yaml"


class Recorder:
    def __init__(self):
        self.messages = []

    def write(self, topic, step, message):
        self.messages.append((topic, step, message))


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_study_trial_runs_and_knowledge_spreads():
    """The study's mix for half its length (the whole study runs in docs/results: scripts/run sweep)."""
    study = load_experiment(STUDY)
    spec = study.spec("T20K", 0)
    assert (spec.kinds.count("I"), spec.kinds.count("M"), spec.world.n_targets, spec.iterations) == (45, 5, 100, 20000)
    rows = run_trial(study.spec("T20K", 0, 10000))
    assert [r["iteration"] for r in rows] == list(range(0, 10001, 100))
    assert rows[0]["knowledge_pct"] == pytest.approx(10.0)  # 5 M robots of 50 know everything
    assert max(r["knowledge_pct"] for r in rows) > 10.0 + 10.0  # knowledge spread well beyond the innate
    assert rows[-1]["grafted"] > 0
    assert rows[-1]["delivered"] > 0


def test_same_seed_same_trial_different_seed_different():
    experiment = load_experiment(DEMO)
    a, b = Recorder(), Recorder()
    rows_a = run_trial(experiment.spec("demo", 0, 800), sinks=[a])
    rows_b = run_trial(experiment.spec("demo", 0, 800), sinks=[b])
    assert rows_a == rows_b
    assert a.messages == b.messages
    c = Recorder()
    run_trial(experiment.spec("demo", 1, 800), sinks=[c])
    assert c.messages != a.messages


def test_messages_of_a_step_reach_brains_next_step():
    spec = load_experiment(DEMO).spec("demo", 0, 600)
    sink = Recorder()
    run_trial(spec, sinks=[sink])
    queries = [(s, m) for t, s, m in sink.messages if t == "/knowledge/query"]
    responses = [(s, m) for t, s, m in sink.messages if t == "/knowledge/response"]
    assert queries
    assert responses
    announced = {(m.asker, m.query_id, s) for s, m in queries}
    for step, response in responses:
        # An answer is sent exactly one step after an announcement of the query it answers.
        assert (response.asker, response.query_id, step - 1) in announced
    assert all(isinstance(m, KnowledgeQuery) and m.step == s for s, m in queries)


def test_sharing_off_sends_nothing():
    spec = load_experiment(STUDY).spec("NL", 0, 1500)
    rows = run_trial(spec)
    assert rows[-1]["queries_sent"] == rows[-1]["responses_sent"] == rows[-1]["grafted"] == 0
    assert {r["knowledge_pct"] for r in rows} == {10.0}


def test_progress_is_reported():
    spec = load_experiment(DEMO).spec("demo", 0, 500)
    seen = []
    run_trial(spec, progress=lambda done, total: seen.append((done, total)), progress_every=100)
    assert seen == [(k, 500) for k in range(100, 501, 100)]


def test_lossy_links_lose_messages_deterministically():
    spec = load_experiment(DEMO).spec("demo", 0, 1500)
    lossy_brain = dataclasses.replace(spec.brain, link_loss=0.5)
    lossy = dataclasses.replace(spec, brain=lossy_brain)
    clean_rows, lossy_rows, again = run_trial(spec), run_trial(lossy), run_trial(lossy)
    assert lossy_rows == again
    assert lossy_rows[-1]["grafted"] < clean_rows[-1]["grafted"]


@pytest.mark.slow
def test_range_bus_changes_nothing(tmp_path, monkeypatch):
    """Handing brains only the messages in range gives the same trial as handing them all."""
    from ephem_bringup import engine
    config = tmp_path / "crowd.yaml"
    config.write_text(
        f"extends: {ROOT / 'config' / 'defaults.yaml'}\n"
        "world: {arena_width: 40.0, arena_height: 40.0, target_counts: [100, 100, 100, 100]}\n"
        "brain: {comm_range: 3.0}\n"
        "trial: {iterations: 400, robots: {I: 180, M: 20}}\nconditions: {crowd: {}}\n"
    )
    spec = load_experiment(config).spec("crowd", 0)
    calls = []
    cut = engine.RangeBus.heard_by

    def counted(self, observations, inbox):
        heard = cut(self, observations, inbox)
        calls.append(sum(map(len, heard)) < len(inbox) * len(observations))
        return heard

    monkeypatch.setattr(engine.RangeBus, "heard_by", counted)
    with_cut = run_trial(spec)
    assert any(calls)  # the cut was active and dropped far-away messages
    monkeypatch.setattr(engine.RangeBus, "heard_by", lambda self, observations, inbox: [inbox] * len(observations))
    assert run_trial(spec) == with_cut
    assert with_cut[-1]["grafted"] > 0
