"""Bags: round trip, metadata, killed and interrupted writers, write errors."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml
from analysis_helpers import DEMO, ITERATIONS, child_env

from ephem_analysis.bags import iter_messages, read_bag, read_info
from ephem_analysis.bags import PARTIAL_FILE, BagError, BagWriter, recover_bag

STORAGES = ("mcap", "sqlite3")


# ---------------------------------------------------------------------------
# round trip


@pytest.mark.parametrize("storage", STORAGES)
def test_bag_gives_the_live_metrics(demo_bags, storage):
    rows, _, bags = demo_bags
    result = read_bag(bags[storage])
    assert result.complete
    assert result.steps == ITERATIONS
    assert result.rows == rows
    assert len(rows) == ITERATIONS // 100 + 1


@pytest.mark.parametrize("storage", STORAGES)
def test_anyreader_reads_every_message_back(demo_bags, storage):
    from rosbags.highlevel import AnyReader

    _, written, bags = demo_bags
    with AnyReader([bags[storage]]) as reader:  # no typestore given: definitions come from the bag
        assert reader.message_count == len(written)
        topics = {c.topic: c.msgtype for c in reader.connections}
    assert topics["/clock"] == "rosgraph_msgs/msg/Clock"
    assert topics["/knowledge/query"] == "ephem_interfaces/msg/KnowledgeQuery"
    assert topics["/robot_0/knowledge"] == "ephem_interfaces/msg/KnowledgeState"
    assert topics["/world/events"] == "ephem_interfaces/msg/WorldEvent"
    assert topics["/world/state"] == "ephem_interfaces/msg/WorldState"
    read = [(topic, message) for topic, _, message in iter_messages(bags[storage])]
    # time order equals write order per topic (the bag sorts by time stamp only)
    by_topic_read: dict[str, list] = {}
    by_topic_written: dict[str, list] = {}
    for topic, message in read:
        by_topic_read.setdefault(topic, []).append(message)
    for topic, _, message in written:
        by_topic_written.setdefault(topic, []).append(message)
    assert by_topic_read == by_topic_written


@pytest.mark.parametrize("storage", STORAGES)
def test_metadata_is_rosbag2_v9_with_the_trial(demo_bags, demo_spec, storage):
    _, written, bags = demo_bags
    meta = yaml.safe_load((bags[storage] / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9
    assert meta["storage_identifier"] == storage
    assert meta["message_count"] == len(written)
    assert meta["duration"]["nanoseconds"] == (ITERATIONS - 1) * round(demo_spec.world.dt * 1e9)  # step * dt
    custom = meta["custom_data"]
    assert all(isinstance(v, str) for v in custom.values())
    assert json.loads(custom["ephem.spec"]) == json.loads(json.dumps(demo_spec.to_dict()))
    assert custom["ephem.condition"] == "demo"
    assert custom["ephem.seed"] == str(demo_spec.seed)
    assert custom["ephem.trial"] == "0"
    assert custom["ephem.version"].startswith("ephem ")
    assert custom["ephem.last_step"] == str(ITERATIONS - 1)
    for topic in meta["topics_with_message_count"]:
        assert topic["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    assert not (bags[storage] / PARTIAL_FILE).exists()
    assert read_info(bags[storage])["spec"]["seed"] == demo_spec.seed


# ---------------------------------------------------------------------------
# errors


def test_writer_errors_name_the_path(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    with pytest.raises(BagError, match=str(blocker / "bag")):
        BagWriter(blocker / "bag", {})
    existing = tmp_path / "exists"
    existing.mkdir()
    with pytest.raises(BagError, match=f"{existing}: exists already"):
        BagWriter(existing, {})
    with pytest.raises(BagError, match="unknown storage"):
        BagWriter(tmp_path / "x", {}, storage="rosbag1")
    writer = BagWriter(tmp_path / "ok", {})
    with pytest.raises(BagError, match="not an ephem message"):
        writer.write("/x", 0, "a string")
    writer.close()
    writer.close()  # idempotent
    with pytest.raises(BagError, match="closed"):
        writer.write("/clock", 1, 1)


def test_reader_errors_name_the_path(tmp_path, demo_bags):
    with pytest.raises(BagError, match=str(tmp_path / "missing")):
        read_bag(tmp_path / "missing")
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 9}\n")
    with pytest.raises(BagError, match=f"{foreign}: not an ephem bag"):
        read_bag(foreign)


# ---------------------------------------------------------------------------
# killed, interrupted and failing writers (child processes)

WRITER = textwrap.dedent("""
    import sys, time
    from ephem_analysis.bags import BagWriter, BagError
    from ephem_core.messages import KnowledgeState
    path, storage, mode = sys.argv[1:4]
    spec = {"world": {"dt": 0.01}, "condition": "kill", "trial": 0, "kinds": "I", "iterations": 10**6}
    writer = BagWriter(path, spec, storage=storage, flush_every_steps=100)
    if mode == "full":
        import resource, signal
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (120_000, 120_000))
    try:
        for step in range(10**6):
            writer.write("/clock", step, step)
            writer.write("/robot_0/knowledge", step, KnowledgeState(
                step, "robot_0", "I", 0, step % 16, [step, -1, -1, -1], "graft", 0, "", step, 0, step, 0, 0, 0, 0))
            if step % 100 == 0:
                print(step, flush=True)  # the writer flushed steps < step before this step's first message
            if mode == "kill":
                time.sleep(0.0002)
    except BagError as error:
        print("BagError:", error, flush=True)
        sys.exit(3)
""")


def expected_messages(steps: int) -> list[tuple[str, object]]:
    from ephem_core.messages import KnowledgeState

    out: list[tuple[str, object]] = []
    for step in range(steps):
        out.append(("/clock", step))
        out.append(("/robot_0/knowledge", KnowledgeState(
            step, "robot_0", "I", 0, step % 16, [step, -1, -1, -1], "graft", 0, "", step, 0, step, 0, 0, 0, 0)))
    return out


def assert_prefix(bag: Path, at_least_steps: int) -> int:
    """The bag holds exactly the first k steps written, k >= at_least_steps; returns k."""
    read = [(topic, message) for topic, _, message in iter_messages(bag)]
    steps = sum(1 for topic, _ in read if topic == "/clock")
    assert steps >= at_least_steps
    # a step's knowledge message may be missing only for the last step
    assert read == expected_messages(steps)[: len(read)]
    assert len(read) >= 2 * steps - 1
    return steps


@pytest.mark.subprocess
@pytest.mark.parametrize("storage", STORAGES)
def test_sigkilled_writer_loses_at_most_the_last_flush_interval(tmp_path, storage):
    bag = tmp_path / "killed"
    child = subprocess.Popen([sys.executable, "-c", WRITER, str(bag), storage, "kill"], stdout=subprocess.PIPE,
                             text=True, env=child_env())
    try:
        flushed = 0
        while flushed < 500:
            line = child.stdout.readline()
            assert line, "writer ended early"
            flushed = int(line)
        time.sleep(0.03)  # kill somewhere inside a flush interval
        child.send_signal(signal.SIGKILL)
        rest, _ = child.communicate(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
    flushed = max([flushed] + [int(x) for x in rest.split()])
    assert not (bag / "metadata.yaml").exists()
    with pytest.raises(BagError, match=rf"{bag}: bag was never closed.*analyze --recover"):
        read_bag(bag)
    result = recover_bag(bag)
    assert result.recovered
    assert result.backup.exists()
    steps = assert_prefix(bag, flushed)
    assert result.last_step == steps - 1
    info = read_info(bag)
    assert info["spec"]["condition"] == "kill"
    assert "recovered" in info
    assert not recover_bag(bag).recovered  # a complete bag is left alone


@pytest.mark.subprocess
@pytest.mark.parametrize("storage", STORAGES)
def test_disk_full_raises_and_keeps_the_flushed_data(tmp_path, storage):
    bag = tmp_path / "full"
    done = subprocess.run([sys.executable, "-c", WRITER, str(bag), storage, "full"], capture_output=True,
                          text=True, env=child_env(), timeout=60)
    assert done.returncode == 3, done.stderr
    message = done.stdout.strip().splitlines()[-1]
    assert message.startswith(f"BagError: {bag}: ")
    assert "--recover" in message
    flushed = max(int(x) for x in done.stdout.split() if x.isdigit())
    recover_bag(bag)
    assert_prefix(bag, flushed - 100)  # the flush at `flushed` itself may be the one that failed


TRIAL = textwrap.dedent("""
    import os, signal, sys
    from ephem_analysis.bags import BagWriter
    from ephem_bringup.engine import run_trial
    from ephem_core.config import load_experiment
    config, bag, storage, mode = sys.argv[1:5]
    spec = load_experiment(config).spec("demo", 0, 4000)
    writer = BagWriter(bag, spec.to_dict(), storage=storage)
    # A shell's background job inherits SIGINT ignored; this child must see it.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    if mode == "term":  # what the record node does: close in the handler, then leave
        def on_term(signum, frame):
            writer.close()
            os._exit(0)
        signal.signal(signal.SIGTERM, on_term)
    def progress(done, total):
        print(done, flush=True)
        if done == 300:  # wait here for the test's signal (bounded), so the trial cannot end first
            import time
            time.sleep(120)
    with writer:  # SIGINT: KeyboardInterrupt leaves the with block, which closes the bag
        run_trial(spec, sinks=[writer], progress=progress, progress_every=100)
""")


@pytest.mark.subprocess
@pytest.mark.timeout(240)
@pytest.mark.parametrize(("storage", "mode"), [("mcap", "int"), ("sqlite3", "term")])
def test_interrupted_trial_leaves_a_closed_readable_bag(tmp_path, demo_bags, storage, mode):
    live_rows, _, _ = demo_bags
    bag = tmp_path / "interrupted"
    child = subprocess.Popen([sys.executable, "-c", TRIAL, str(DEMO), str(bag), storage, mode],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=child_env())
    try:
        while int(child.stdout.readline() or 0) < 300:
            pass
        child.send_signal(signal.SIGINT if mode == "int" else signal.SIGTERM)
        # A bound for a hang, not a speed limit: a fresh-clone run beside a 2-trial ROS study (load about 10)
        # once took more than 20 s here.
        _, err = child.communicate(timeout=60)
        assert child.returncode in (0, 130, -signal.SIGINT), err[-2000:]
    finally:
        if child.poll() is None:
            child.kill()
    assert (bag / "metadata.yaml").exists()
    assert not (bag / PARTIAL_FILE).exists()
    result = read_bag(bag)  # no recovery needed
    assert not result.complete
    assert 300 <= result.steps < 4000
    # every row it has equals the live run's row (same spec and seed, rows only depend on the past)
    n = min(len(result.rows), len(live_rows))
    assert n >= 3
    assert result.rows[:n] == live_rows[:n]


def test_type_hashes_match_the_ros_build(demo_bags):
    """Where the interfaces are built, rosbags' RIHS01 equals rosidl's (so ros2 bag tools agree)."""
    from analysis_helpers import ROOT

    from ephem_analysis.bags import typestore

    share = ROOT / "install" / "ephem_interfaces" / "share" / "ephem_interfaces" / "msg"
    described = sorted(share.glob("*.json"))
    if not described:
        pytest.skip("ephem_interfaces is not built (no install/.../msg/*.json)")
    for path in described:
        expected = json.loads(path.read_text())["type_hashes"][0]
        assert typestore().hash_rihs01(expected["type_name"]) == expected["hash_string"], path.name
