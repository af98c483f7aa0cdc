"""Every trial says whether it is clean (issue 15): the audit, the bag's verdict, the writer's flushes.

No ROS here: bags are written with the inproc engine's BagWriter, then cut,
forged or left short the way a late, killed or fooled recorder would leave them.
"""

from __future__ import annotations

from ephem_core.messages import KnowledgeState

import json
from dataclasses import replace

import pytest

from ephem_analysis.bags import BagWriter, read_bag, read_info
from ephem_core.integrity import TrialAudit, parse_trial_end, trial_end_text
from ephem_core.messages import ROBOT_MISSING, KnowledgeQuery, KnowledgeResponse, WorldEvent

from .helpers import THREE, inproc



@pytest.fixture(scope="module")
def clean_run():
    spec, rows, messages = inproc(THREE, "in_range")
    return spec, rows, messages


def write_bag(path, spec, messages, keep=lambda topic, step, message: True, closing=None):
    with BagWriter(path, spec.to_dict(), flush_every_steps=100) as writer:
        for topic, step, message in messages:
            if keep(topic, step, message):
                writer.write(topic, step, message)
        for key, value in (closing or {}).items():
            writer.set_closing_data(key, value)
    return path


def test_a_clean_bag_is_clean(clean_run, tmp_path):
    spec, rows, messages = clean_run
    result = read_bag(write_bag(tmp_path / "bag", spec, messages))
    assert result.complete
    assert result.clean
    assert result.verdict.reasons == []
    assert result.rows == rows


def test_late_recorder_bag_is_incomplete(clean_run, tmp_path):
    """Item 1: a recorder 786 steps late holds the last step, but not the first ones."""
    spec, _, messages = clean_run
    bag = write_bag(tmp_path / "late", spec, messages, keep=lambda topic, step, message: step >= 786)
    result = read_bag(bag)
    assert not result.complete
    assert not result.clean
    assert result.verdict.status == "incomplete"
    assert any("786 of 1500 steps missing on /clock (0-785)" in r for r in result.verdict.reasons), result.verdict


def test_a_gap_in_the_middle_is_incomplete(clean_run, tmp_path):
    spec, _, messages = clean_run
    bag = write_bag(tmp_path / "gap", spec, messages,
                    keep=lambda topic, step, message: not (topic == "/clock" and 700 <= step < 710))
    result = read_bag(bag)
    assert not result.complete
    assert "10 of 1500 steps missing on /clock (700-709)" in result.verdict.reasons[0]
    assert result.steps == 700  # rows stop before the gap


def test_a_forged_clock_far_ahead_does_not_complete_a_cut_bag(clean_run, tmp_path):
    """Item 9: one /clock at 10^6 s made an interrupted trial read as complete."""
    spec, _, messages = clean_run
    cut = [m for m in messages if m[1] < 600] + [("/clock", 100_000_000, 100_000_000)]
    result = read_bag(write_bag(tmp_path / "forged", spec, cut))
    assert not result.complete
    assert result.steps == 600
    assert any("/clock repeated or outside" in r for r in result.verdict.reasons), result.verdict


def test_robot_missing_and_refusals_make_a_trial_perturbed(clean_run, tmp_path):
    """Item 2: ROBOT_MISSING events and transport refusals mark a complete bag perturbed."""
    spec, _, messages = clean_run
    state = next(m for topic, _, m in messages if topic == "/robot_0/knowledge")
    refused = type(state)(**{**{f: getattr(state, f) for f in state.__dataclass_fields__},
                             "step": 500, "event": "reject", "reason": "transport: sender is not a robot of this trial",
                             "rejected": 7})
    forged = messages + [("/world/events", 1000, WorldEvent(1000, ROBOT_MISSING, 1, -1, -1, 255)),
                         ("/robot_0/knowledge", 500, refused)]
    forged.sort(key=lambda m: m[1])
    result = read_bag(write_bag(tmp_path / "perturbed", spec, forged))
    assert result.complete
    assert not result.clean
    assert result.verdict.status == "perturbed"
    reasons = " | ".join(result.verdict.reasons)
    assert "robots missing: 1 (robot_1 at step 1000)" in reasons
    assert "foreign messages refused by robots: 7" in reasons
    assert result.verdict.counts["robots_missing"] == 1


def test_the_recorders_live_verdict_is_kept(clean_run, tmp_path):
    """What only the live recorder saw (a foreign publisher, an interruption) survives in the bag."""
    spec, _, messages = clean_run
    recorder = TrialAudit(spec.iterations, spec.robot_names)
    recorder.refuse_foreign("a publisher of an unexpected node on /clock")
    live = recorder.verdict()
    bag = write_bag(tmp_path / "live", spec, messages, closing={"ephem.integrity": json.dumps(live.to_dict())})
    assert json.loads(read_info(bag)["integrity"])["perturbed"] is True
    result = read_bag(bag)
    assert result.complete
    assert not result.clean
    assert "publisher of an unexpected node on /clock" in result.verdict.reasons[0]


def test_audit_counts_and_end_announcement():
    audit = TrialAudit(10, ["robot_0"], state_period=5)
    for step in range(10):
        audit.clock(step)
    audit.world_state(0)
    audit.world_state(5)
    audit.knowledge_state(KnowledgeState(0, "robot_0", "I", 0, 0, [-1] * 4, "spawn", 255, "", 0, 0, 0, 0, 0, 0, 0))
    assert audit.verdict().clean
    assert not audit.verdict(end_required=True).complete  # live: the world never said it ended
    audit.end = parse_trial_end(trial_end_text(10, 0), 10)
    assert audit.verdict(end_required=True).clean
    assert parse_trial_end(trial_end_text(11, 0), 10) is None  # another trial's end
    assert parse_trial_end(trial_end_text(7, 0, 10), 10) == {"finished": 7, "command_timeouts": 0}  # stopped early
    assert parse_trial_end("[" * 100_000, 10) is None
    audit.clock(3)
    audit.clock(10**9)
    assert audit.verdict().perturbed
    assert audit.clock_repeats == 1
    assert audit.clock_outside == 1


def test_a_far_future_stamp_does_not_turn_flushing_off(clean_run, tmp_path):
    """Item 10: the next flush was computed from the message's own step (2^32 - 1: never again)."""
    spec, _, messages = clean_run
    writer = BagWriter(tmp_path / "flush", spec.to_dict(), flush_every_steps=100)
    flushes = []
    original = writer._flush_locked
    current = {"step": 0}
    writer._flush_locked = lambda: (flushes.append(current["step"]), original())[1]
    query = next(m for topic, _, m in messages if topic == "/knowledge/query")
    current["step"] = 2**32 - 1
    writer.write("/knowledge/query", 2**32 - 1, query)
    for step in range(1, 1000):
        current["step"] = step
        writer.write("/clock", step, step)
    writer.close()
    # After the forged stamp, flushing goes on every 100 steps (a few catch-up flushes at most).
    later = [s for s in flushes if s < 2**32 - 1]
    assert later == list(range(200, 1000, 100)), flushes


def _analyze(*args):
    from entry_points import run_entry_point

    done = run_entry_point("ephem_analysis.analyze_main", [*args, "--quiet"])  # python -m ..., in this process
    return done.returncode, done.stdout + done.stderr


@pytest.mark.timeout(240)
def test_analyze_leaves_unclean_trials_out_and_says_why(clean_run, tmp_path):
    """Item 1: analyze exited 0 and used a bag missing its first 786 steps; now it is left out, with why."""
    from ephem_core.config import load_experiment

    spec, _, messages = clean_run
    experiment = load_experiment(THREE)
    run = tmp_path / "run"
    write_bag(run / "t0", spec, messages)
    write_bag(run / "t1", experiment.spec("in_range", 1), messages, keep=lambda topic, step, message: step >= 786)
    missing = sorted(messages + [("/world/events", 1000, WorldEvent(1000, ROBOT_MISSING, 1, -1, -1, 255))],
                     key=lambda m: m[1])
    write_bag(run / "t2", experiment.spec("in_range", 2), missing)
    code, text = _analyze(run, "--out", tmp_path / "a")
    assert code == 0, text
    report = (tmp_path / "a" / "report.md").read_text()
    assert "t1: incomplete" in report
    assert "786 of 1500 steps missing on /clock" in report
    assert "t2: perturbed (robots missing: 1 (robot_1 at step 1000))" in report
    table = (tmp_path / "a" / "conditions" / "in_range.csv").read_text().splitlines()
    assert table[1].split(",")[1] == "1"  # n: the clean trial alone
    # --include-perturbed keeps the complete but perturbed trial, and the report says so.
    code, text = _analyze(run, "--out", tmp_path / "b", "--include-perturbed")
    assert code == 0, text
    assert "INCLUDED in the statistics (--include-perturbed)" in (tmp_path / "b" / "report.md").read_text()
    table = (tmp_path / "b" / "conditions" / "in_range.csv").read_text().splitlines()
    assert table[1].split(",")[1] == "2"
    # Nothing clean left: a non-zero exit.
    (run / "t0").rename(tmp_path / "t0")
    code, text = _analyze(run, "--out", tmp_path / "c")
    assert code == 3, text
    assert "no clean trial left" in text, text


def test_forged_recorded_topics_do_not_inflate_the_metrics(clean_run, tmp_path):
    """Item 9: one forged KnowledgeState set `grafted` to 4294967318; 100 forged DELIVERY events made 11 into 111."""
    spec, rows, messages = clean_run
    state = next(m for topic, _, m in messages if topic == "/robot_0/knowledge")
    forged_state = type(state)(**{**{f: getattr(state, f) for f in state.__dataclass_fields__},
                                  "step": 700, "event": "graft", "grafted": 2**32 - 1})
    delivery = next(m for topic, _, m in messages if topic == "/world/events" and m.kind == 2)
    forged = messages + [("/robot_0/knowledge", 700, forged_state)]
    forged += [("/world/events", 800, WorldEvent(800, 2, delivery.robot, -1, delivery.target, delivery.colour))
               for _ in range(100)]
    forged.sort(key=lambda m: m[1])
    result = read_bag(write_bag(tmp_path / "forged", spec, forged))
    assert result.rows == rows  # nothing counted that the robots and the world did not do
    reasons = " | ".join(result.verdict.reasons)
    assert "knowledge state: grafted grew faster than a robot can: 1" in reasons, reasons
    assert "world event: target delivered twice: 100" in reasons, reasons
    assert not result.clean


def test_a_bag_without_a_robots_final_knowledge_state_is_incomplete(clean_run, tmp_path):
    """Every /clock step and world state there, but robot_1's last KnowledgeState lost: not complete.

    A robot publishes a state only when its knowledge changes, and each of its commands
    tells the world how many it has published; the world's end-of-trial announcement
    names each robot's count and the step of its last one, and the recorder writes
    each robot's final (number, step) from there into the bag's verdict, as here.
    """
    spec, _, messages = clean_run
    recorder = TrialAudit(spec.iterations, spec.robot_names)
    for topic, _, message in messages:
        recorder.message(topic, message)
    states = [(i, m) for i, (topic, _, m) in enumerate(messages) if topic.endswith("/knowledge")]
    last = {m.robot: (m.seq, m.step) for _, m in states}  # in publishing order: the last one wins
    recorder.take_end(parse_trial_end(end_text(spec, messages), spec.iterations))
    assert recorder.finals == last
    closing = {"ephem.integrity": json.dumps(recorder.verdict().to_dict())}
    assert read_bag(write_bag(tmp_path / "whole", spec, messages, closing=closing)).clean
    dropped = max(i for i, m in states if m.robot == "robot_1")
    cut = [m for i, m in enumerate(messages) if i != dropped]
    result = read_bag(write_bag(tmp_path / "cut", spec, cut, closing=closing))
    assert not result.complete, result.verdict
    assert result.verdict.status == "incomplete", result.verdict
    reason = f"final knowledge state of 1 robot(s) missing: robot_1 (step {last['robot_1'][1]})"
    assert any(reason in r for r in result.verdict.reasons), result.verdict


# ---------------------------------------------------------------- every knowledge state, not only the last


def test_a_lost_knowledge_state_makes_the_bag_incomplete(tmp_path):
    # A state with states of its robot before and after it lost (as under the rogue flood): the three-robot
    # trial run long enough for an I robot to graft and forget (4 states each by step 4000).
    spec, rows, messages = inproc(THREE, "in_range", 4000)
    states: dict[str, list] = {}
    for _, _, m in messages:
        if isinstance(m, KnowledgeState):
            states.setdefault(m.robot, []).append(m)
    robot, chain = next((name, found) for name, found in sorted(states.items()) if len(found) >= 3)
    before, lost, after = chain[0], chain[1], chain[2]
    bag = write_bag(tmp_path / "bag", spec, messages, keep=lambda topic, step, m: m is not lost)
    result = read_bag(bag)
    assert not result.complete, result.verdict
    assert result.verdict.status == "incomplete", result.verdict
    # Named by the states' own numbers (KnowledgeState.seq): that state of the robot is not in the bag.
    assert (f"incomplete: knowledge states missing for 1 robot(s): {robot} (state {lost.seq}, between steps "
            f"{before.step} and {after.step})" in result.verdict.reasons), result.verdict.reasons
    assert result.verdict.counts["state_gaps"] == {robot: 1}


def test_states_before_a_late_match_are_named_apart_from_states_lost_in_the_trial():
    """A robot's first recorded state numbered above 0: published before the recorder had its writer when the
    recorder matched it late (issue 29), a loss otherwise; a hole between recorded numbers is always a loss."""
    from ephem_core.integrity import TrialAudit
    from ephem_core.messages import KnowledgeState

    def state(robot: str, seq: int, step: int) -> KnowledgeState:
        return KnowledgeState(step, robot, "I", 0, 0, [-1] * 4, "spawn" if seq == 0 else "reject", 255, "",
                              0, 0, 0, 0, 0, seq, 0, seq=seq)

    audit = TrialAudit(100, ["robot_0", "robot_1", "robot_2"], 100)
    for robot, numbers in (("robot_0", [0, 1, 2]), ("robot_1", [3, 4, 6]), ("robot_2", [2, 3])):
        for seq in numbers:
            audit.knowledge_state(state(robot, seq, 10 * seq))
    audit.matched_late["robot_1"] = 25
    lost, early = audit.state_gaps()
    assert sorted(lost) == ["robot_1", "robot_2"]
    assert list(early) == ["robot_1"]
    assert early["robot_1"][0].describe() == "states 0-2, before step 30"
    assert lost["robot_1"][0].describe() == "state 5, between steps 40 and 60"
    assert lost["robot_2"][0].describe() == "states 0-1, before step 20"  # matched in time: lost
    reasons = audit.verdict().reasons
    assert any(r.startswith("incomplete: knowledge states published before the recorder matched their writer "
                            "for 1 robot(s): robot_1 (states 0-2") for r in reasons), reasons
    assert any(r.startswith("incomplete: knowledge states missing for 2 robot(s): robot_1 (state 5") for r in reasons)


def test_a_robot_of_which_nothing_was_recorded_makes_the_bag_incomplete():
    """Every robot publishes its spawn state at its first step: a robot with no state and no final state
    heard (its latched latest lost too) lost all it published. Not one declared missing or matched late."""
    def spawn(robot: str) -> KnowledgeState:
        return KnowledgeState(0, robot, "I", 0, 0, [-1] * 4, "spawn", 255, "", 0, 0, 0, 0, 0, 0, 0, seq=0)

    names = [f"robot_{i}" for i in range(5)]
    audit = TrialAudit(10, names, 100)
    for step in range(10):
        audit.clock(step)
    audit.world_state(0)
    audit.knowledge_state(spawn("robot_0"))
    audit.finals["robot_0"] = (0, 0)  # its number and step, from the world's end
    audit.matched_late["robot_2"] = 3
    audit.world_event(WorldEvent(0, ROBOT_MISSING, 3))
    assert audit.silent_robots() == ["robot_1", "robot_4"]
    verdict = audit.verdict()
    assert not verdict.complete
    assert "incomplete: no knowledge state recorded of 2 robot(s): robot_1, robot_4" in verdict.reasons
    assert verdict.counts["robots_without_states"] == 2
    for name in ("robot_1", "robot_4"):
        audit.knowledge_state(spawn(name))
    assert audit.silent_robots() == []


def test_a_state_numbered_after_the_robots_final_one_is_foreign():
    """The world's end names robot_0's final state as its number 1 (it published 2): a recorded number 2 is
    no state of that robot, and the trial is perturbed; robot_1's final state, never recorded, is missing."""
    def state(robot: str, seq: int) -> KnowledgeState:
        return KnowledgeState(seq, robot, "I", 0, 0, [-1] * 4, "spawn" if seq == 0 else "reject", 255, "",
                              0, 0, 0, 0, 0, seq, 0, seq=seq)

    audit = TrialAudit(10, ["robot_0", "robot_1"], 100)
    for step in range(10):
        audit.clock(step)
    audit.world_state(0)
    for robot, seq in (("robot_0", 0), ("robot_0", 1), ("robot_0", 2), ("robot_1", 0)):
        audit.knowledge_state(state(robot, seq))
    audit.take_end(parse_trial_end(trial_end_text(10, 0, 10, None, [(2, 1, 0), (2, 7, 0)]), 10))
    assert audit.after_final() == {"robot_0": 1}
    verdict = audit.verdict()
    assert verdict.perturbed
    assert not verdict.complete
    assert "knowledge states numbered after the robot's final one for 1 robot(s): robot_0 (1)" in verdict.reasons
    assert "incomplete: final knowledge state of 1 robot(s) missing: robot_1 (step 7)" in verdict.reasons
    # What the world announced is read back only when it is a count per robot.
    for wrong in ("[[1, -2, 0]]", "[[1.5, 2, 0]]", "[[1, 2]]", "[[1, 2, -1]]"):
        assert "published" not in parse_trial_end(f'{{"finished": 10, "published": {wrong}}}', 10), wrong


def end_text(spec, messages) -> str:
    """The world's end announcement of a recorded trial: per robot its states, its last one's step, and its
    knowledge messages, as its commands counted them."""
    states, steps, sent = {}, {}, {}
    for _, _, m in messages:
        if isinstance(m, KnowledgeState):
            states[m.robot], steps[m.robot] = m.seq + 1, m.step
        elif isinstance(m, (KnowledgeQuery, KnowledgeResponse)):
            sender = m.asker if isinstance(m, KnowledgeQuery) else m.responder
            sent[sender] = sent.get(sender, 0) + 1
    published = [(states.get(n, 0), steps.get(n, -1), sent.get(n, 0)) for n in spec.robot_names]
    return trial_end_text(spec.iterations, 0, spec.iterations, None, published)


def test_a_lost_knowledge_message_makes_the_bag_incomplete_and_a_stray_one_perturbed(clean_run, tmp_path):
    """The world counts each robot's queries and responses (its commands' knowledge_sent) and announces them:
    a recording without one of them is incomplete, one with a message more of a robot is perturbed."""
    spec, _, messages = clean_run
    query = next(m for _, _, m in messages if isinstance(m, KnowledgeQuery))
    audits = []
    for fed in ([m for m in messages if m[2] is not query],
                [*messages, ("/knowledge/query", query.step, replace(query, seq=query.seq + 50))]):
        audit = TrialAudit(spec.iterations, spec.robot_names, spec.world.state_period)
        for topic, _, m in fed:
            audit.message(topic, m)
        audit.take_end(parse_trial_end(end_text(spec, messages), spec.iterations))
        audits.append(audit.verdict())
    lost, stray = audits
    assert not lost.complete, lost
    assert not lost.perturbed, lost
    assert lost.counts["knowledge_missing"] == {query.asker: 1}
    assert any(r.startswith(f"incomplete: knowledge messages missing for 1 robot(s), 1 in all: {query.asker} (1 of ")
               for r in lost.reasons), lost.reasons
    assert stray.complete, stray
    assert stray.perturbed, stray
    assert stray.counts["knowledge_beyond"] == {query.asker: 1}
    late = TrialAudit(spec.iterations, spec.robot_names, spec.world.state_period)  # its writer matched late
    for topic, _, m in messages:
        if m is not query:
            late.message(topic, m)
    late.matched_late[query.asker] = 0
    late.take_end(parse_trial_end(end_text(spec, messages), spec.iterations))
    late_counts = late.verdict().counts
    assert late_counts["knowledge_before_match"] == {query.asker: 1}
    assert "knowledge_missing" not in late_counts
    whole = TrialAudit(spec.iterations, spec.robot_names, spec.world.state_period)
    for topic, _, m in messages:
        whole.message(topic, m)
    whole.take_end(parse_trial_end(end_text(spec, messages), spec.iterations))
    assert whole.verdict().clean, whole.verdict()


def test_a_forged_knowledge_state_is_out_of_sequence_not_a_loss(clean_run, tmp_path):
    # A rogue's state of robot_0 one graft ahead at step 500 (tests/peers/rogue_peer.py, per-robot transport),
    # and one with counters from nowhere: the bag is complete and perturbed.
    spec, rows, messages = clean_run
    honest = next(m for _, _, m in messages if getattr(m, "robot", "") == "robot_0" and m.event == "graft")
    ahead = replace(honest, step=500, grafted=2)
    wild = replace(honest, step=600, grafted=0xFFFFFFFF)
    forged = [*messages, ("/robot_0/knowledge", 500, ahead), ("/robot_0/knowledge", 600, wild)]
    forged.sort(key=lambda item: item[1])
    result = read_bag(write_bag(tmp_path / "bag", spec, forged))
    assert result.complete, result.verdict
    assert result.verdict.status == "perturbed", result.verdict
    (reason,) = [r for r in result.verdict.reasons if "out of sequence" in r]
    assert reason.startswith("knowledge states out of sequence for 1 robot(s): robot_0"), reason


def test_the_chain_check_of_one_robot():
    from ephem_core.knowledge_chain import COUNTERS, gaps

    def state(step, event, **counters):
        return step, tuple(counters.get(name, 0) for name in COUNTERS), event

    chain = [state(0, "spawn"), state(3, "graft", grafted=1), state(9, "reject", grafted=1, rejected=4),
             state(9, "reject", grafted=1, rejected=5), state(20, "forget", grafted=1, rejected=5, forgotten=1)]
    assert gaps("r", chain) == []
    assert gaps("r", reversed(chain + chain)) == []  # any order, repeats
    # A lost state is no gap here: the audit names it by the states' numbers (ephem_core.state_numbers).
    assert gaps("r", [s for s in chain if s[2] != "graft"]) == []
    (behind,) = gaps("r", [*chain, state(25, "graft", grafted=1, rejected=5, forgotten=1)])
    assert (behind.step, behind.changes) == (25, (("grafted", 0),))  # a graft that grafted nothing
    (down,) = gaps("r", [*chain, state(30, "graft", grafted=2)])  # counters went down
    assert down.changes == (("forgotten", -1), ("rejected", -5))
    (fast,) = gaps("r", [*chain, state(21, "graft", grafted=10, rejected=5, forgotten=1)])
    assert fast.changes == (("grafted", 9),)  # more than 4 grafts a step, over 2 steps
    # An out-of-sequence state is left out: the next genuine one is judged against the last good one.
    assert gaps("r", [*chain, state(21, "graft", grafted=10, rejected=5, forgotten=1),
                      state(22, "graft", grafted=2, rejected=5, forgotten=1)]) == [fast]
    # Restarted at step 30 (its agents process killed, tests/robustness/test_dead_robots.py): a new chain.
    again = [state(30, "spawn"), state(31, "graft", grafted=1), state(35, "forget", grafted=1, forgotten=1)]
    assert gaps("r", chain + again) == []
    assert gaps("r", chain + again[::2]) == []