"""Interrupted recording (issue 8): SIGINT, SIGTERM and SIGKILL to the recorder and to swarm mid-run.

(``sweep`` resuming after a kill is tested with the sweep, tests/analysis/test_analysis_sweep.py.)
"""

from __future__ import annotations

import os
import signal
import subprocess

import pytest

from ephem_analysis.bags import iter_messages, read_bag
from ephem_analysis.bags import BagError

from .helpers import THREE, alive, children_of, module, start, stop, trial_args, wait_idle, wait_until

FLUSH = 200  # --flush-every of the recorders: a SIGKILL loses at most this many iterations
LONG = 100_000  # iterations: the trials are stopped long before their end


def content(bag, first_step: int, before_step: int) -> list:
    """Every message stamped in [first_step, before_step) (clock steps as ints), in a stable order."""
    out = []
    for topic, _, m in iter_messages(bag):
        step = m if isinstance(m, int) else m.step
        if first_step <= step < before_step:
            out.append((topic, step, repr(m)))
    return sorted(out)


def first_clock(bag) -> int:
    return next(step for _, _, step in iter_messages(bag, {"/clock"}))


def read_all(bag) -> int:
    """Read every message with rosbags (the bag is valid and finalised); how many."""
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        return sum(1 for _ in reader.messages())


@pytest.mark.slow
@pytest.mark.timeout(150)
def test_recorder_sigint_sigterm_sigkill(ros_domain, processes, tmp_path):
    trial = trial_args(THREE, "in_range", LONG)
    names = ["int", "term", "kill_mcap", "kill_sqlite3"]
    recorders = {}
    for name in names:
        storage = name.split("_")[1] if name.startswith("kill") else "mcap"
        recorders[name] = start(processes, module("ephem_analysis.record_main", *trial, "--out", tmp_path / name,
                                                  "--storage", storage, "--flush-every", FLUSH))
    for output in recorders.values():
        output.wait_for("recorder ready", 60)
    agents = start(processes, module("ephem_agent.agents_main", *trial, "--wait-for-recorder", "--recorders", "4"))
    # The world waits for all four recorder nodes (each would otherwise miss the first steps).
    world = start(processes, module("ephem_world.world_main", *trial, "--wait-for-recorder", "--recorders", "4",
                                    "--command-timeout", "30"))
    world.wait_for("progress 3000/", 60)
    # SIGTERM mid-run: the bag is finalised and valid.
    stop_term = recorders["term"]
    stop_term.process.send_signal(signal.SIGTERM)
    stop_term.finish("recorder (SIGTERM)", 30, codes=(143,))  # finalised, and not a success: the trial went on
    world.wait_for("progress 5000/", 60)
    # Freeze the world so the recorders catch up and hold the same steps, then SIGKILL two, SIGINT one.
    os.kill(world.process.pid, signal.SIGSTOP)
    for name in ("int", "kill_mcap", "kill_sqlite3"):  # each has taken everything off the wire
        wait_idle(recorders[name].process.pid)
    for name in ("kill_mcap", "kill_sqlite3"):
        os.kill(recorders[name].process.pid, signal.SIGKILL)
        recorders[name].finish(name, 10, codes=(-signal.SIGKILL,))
    stop(recorders["int"], "recorder (SIGINT)", codes=(130,))
    os.kill(world.process.pid, signal.SIGCONT)
    stop(world, "world", codes=(130,))  # stopped before its end
    stop(agents, "agents", codes=(130,))  # stopped before the end of the trial: not a success

    term = read_bag(tmp_path / "term")
    assert any(r.startswith("interrupted: the recorder was stopped by signal 15") for r in term.verdict.reasons)
    assert not term.complete
    assert term.steps >= 1000
    assert read_all(tmp_path / "term") == term.message_count
    reference = read_bag(tmp_path / "int")
    frozen = reference.steps  # the step the world was frozen in (+1)
    assert not reference.complete
    assert frozen >= 5000
    assert read_all(tmp_path / "int") == reference.message_count
    lost = {}
    for name in ("kill_mcap", "kill_sqlite3"):
        bag = tmp_path / name
        with pytest.raises(BagError, match="never closed"):
            read_bag(bag)
        # The documented recovery: `analyze --recover BAG`.
        recovered = subprocess.run(module("ephem_analysis.analyze_main", "--recover", bag), capture_output=True,
                                   text=True, timeout=60)
        assert recovered.returncode == 0, recovered.stderr
        assert "recovered" in recovered.stdout
        result = read_bag(bag)
        lost[name] = frozen - result.steps
        # At most the last flush interval is lost (and the step being written) ...
        assert 0 <= lost[name] <= FLUSH + 2, (name, result.steps, frozen)
        # ... and everything before it is exactly what the SIGINT'd recorder holds.
        # (from the first step both heard: a recorder discovered late misses the start)
        first = max(first_clock(bag), first_clock(tmp_path / "int"))
        assert first < result.steps - 2000
        assert content(bag, first, result.steps - 1) == content(tmp_path / "int", first, result.steps - 1)
    print(f"\nRECORDER: SIGTERM at step ~{term.steps}: valid bag of {term.message_count} messages; SIGINT at step "
          f"{frozen}: valid, {reference.message_count} messages; SIGKILL (flush every {FLUSH}): steps lost "
          f"{lost} after `analyze --recover`")


SWARM_CASES = {
    "sigint_group": (signal.SIGINT, True, 130),  # Ctrl-C in a terminal: the whole process group
    "sigterm": (signal.SIGTERM, False, 143),
    "sigkill": (signal.SIGKILL, False, -signal.SIGKILL),
}


@pytest.mark.parametrize("case", SWARM_CASES)
@pytest.mark.timeout(90)
def test_swarm_interrupted_leaves_a_valid_bag(ros_domain, processes, tmp_path, case):
    sig, group, code = SWARM_CASES[case]
    out = tmp_path / "run"
    swarm = start(processes, module("ephem_bringup.swarm", *trial_args(THREE, "in_range", LONG), "--out", out))
    swarm.wait_for("progress 1000/", 60)
    children = children_of(swarm.process.pid)
    assert len(children) == 3  # recorder, agents, world
    if group:
        os.killpg(swarm.process.pid, sig)
    else:
        os.kill(swarm.process.pid, sig)
    text = swarm.finish("swarm", 30, codes=(code,))
    # No child outlives swarm, not even after a SIGKILL (they get SIGINT when it dies).
    assert wait_until(lambda: not any(alive(pid) for pid in children), 30), children
    if sig != signal.SIGKILL:
        assert "incomplete" in text
    bag = out / "in_range_trial00"
    assert (bag / "metadata.yaml").exists()
    result = read_bag(bag)
    assert not result.complete
    assert result.steps >= 1000
    assert read_all(bag) == result.message_count
    print(f"\nSWARM {case}: exit {swarm.process.returncode}, bag valid with {result.steps} steps, "
          f"{result.message_count} messages")
