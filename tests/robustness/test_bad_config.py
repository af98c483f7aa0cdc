"""Bad configuration and arguments (issue 8): one clear error line, no traceback, non-zero exit, nothing damaged."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from ephem_analysis.bags import read_bag

from entry_points import run_module_command

from .helpers import DEMO, THREE, module

DEFAULTS = Path(__file__).resolve().parents[2] / "config" / "defaults.yaml"
CONFIGS = {
    "wrong_type": ("trial: {iterations: many, robots: {I: 2, M: 1}}", "trial.iterations"),
    "wrong_brain_type": ("brain: {comm_range: far}\ntrial: {iterations: 100, robots: {I: 2, M: 1}}",
                         "brain.comm_range"),
    "negative_count": ("trial: {iterations: 100, robots: {I: -3, M: 1}}", "trial.robots.I"),
    "zero_robots": ("trial: {iterations: 100, robots: {I: 0, M: 0}}", "needs at least one robot"),
    "too_crowded": ("world: {arena_width: 2.0, arena_height: 2.0, zone_size: 0.5, zone_margin: 0.1, "
                    "target_counts: [1, 1, 1, 1]}\n"
                    "trial: {iterations: 100, robots: {I: 200, M: 1}}", "n_robots"),
    "bad_yaml": ("trial: {iterations: [", "not valid YAML"),
    "unknown_section": ("robots: 3", "unknown section 'robots'"),
}
ENTRY_POINTS = ("swarm", "world", "agents", "record", "sweep")
PREFIX = {"swarm": "swarm:", "world": "world:", "agents": "agents:", "record": "record:",
          "sweep": "sweep:", "analyze": "analyze:"}
# record needs no world package (packages are layered: ephem_analysis does not
# import ephem_world), so it cannot check the world's geometry: it waits for a
# world, which refuses such a config at start (as swarm and sweep do).
NOT_CHECKED = {("record", "too_crowded")}


def command(entry: str, config, tmp: Path, *extra: str) -> list[str]:
    if entry == "sweep":
        return module("ephem_bringup.sweep", config, "--out", tmp / "sweep", "--no-analysis", *extra)
    name = {"swarm": "ephem_bringup.swarm", "world": "ephem_world.world_main", "agents": "ephem_agent.agents_main",
            "record": "ephem_analysis.record_main"}[entry]
    out = {"swarm": ("--out", tmp / "swarm"), "record": ("--out", tmp / "bag")}.get(entry, ())
    return module(name, "--config", config, *out, *extra)


# A hang guard, not a speed limit: a refusal takes a few seconds (imports), a
# hang never ends; on a machine loaded many times over, imports alone have
# taken over 30 s, so the guard is set far above any honest start-up.
HANG_GUARD = 180.0


def check(entry: str, args: list, keyword: str, code: int | None = None, timeout: float = HANG_GUARD,
          process: bool = False) -> str:
    """Run ``args`` (``python -m MODULE ...``); it must fail with one line naming ``keyword``, no traceback (and
    exit ``code``). In this process (the entry point's ``main(argv)``, tests/entry_points.py), or with
    ``process``, as a process of its own: what the interpreter adds (imports, the exit status) is checked
    once per entry point, by its missing-config case."""
    if process:
        try:
            done = subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=timeout,
                                  stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            return f"{entry} {args[2:]}: did not fail within {timeout} s (it waits instead of refusing)"
    else:
        done = run_module_command(args)
    text = done.stdout + done.stderr
    # An error line starts with the entry point's name; so does its notice of running without a trial key.
    notice = f"{PREFIX[entry]} no EPHEM_TRIAL_KEY:"
    lines = [line for line in text.splitlines()
             if (line.startswith(PREFIX[entry]) and not line.startswith(notice)) or " error: " in line]
    problems = []
    if done.returncode == 0 or (code is not None and done.returncode != code):
        problems.append(f"exit {done.returncode}")
    if "Traceback" in text:
        problems.append("traceback")
    if len(lines) != 1:
        problems.append(f"{len(lines)} error lines")
    elif keyword not in lines[0]:
        problems.append(f"error line does not name {keyword!r}")
    return f"{entry} {[str(a) for a in args[2:]]}: {', '.join(problems)}\n{text}" if problems else ""


def run_all(cases: list[tuple]) -> list[str]:
    """Every case in this process, one after the other (they share sys.argv and the standard streams)."""
    return [p for p in (check(*case) for case in cases) if p]


@pytest.mark.subprocess
@pytest.mark.timeout(900)
@pytest.mark.parametrize("entry", ENTRY_POINTS)
def test_bad_configs_fail_with_one_clear_line(entry, tmp_path):
    cases = []
    for name, (text, keyword) in CONFIGS.items():
        if (entry, name) in NOT_CHECKED:
            continue
        config = tmp_path / f"{name}.yaml"
        config.write_text(f"extends: {DEFAULTS}\n{text}\n")
        cases.append((entry, command(entry, config, tmp_path / name), keyword))
    # As a process: the interpreter around main (its imports, the exit status the OS reports).
    missing = check(entry, command(entry, tmp_path / "missing.yaml", tmp_path / "missing"), "no such config file",
                    process=True)
    condition = ("--conditions", "nope") if entry == "sweep" else ("--condition", "nope")
    cases.append((entry, command(entry, DEMO, tmp_path / "cond", *condition), "unknown condition 'nope'"))
    if entry != "sweep":
        cases.append((entry, command(entry, DEMO, tmp_path / "it", "--iterations", "-5"), "--iterations"))
        cases.append((entry, command(entry, DEMO, tmp_path / "tr", "--trial", "-1"), "--trial"))
    else:
        cases.append((entry, command(entry, DEMO, tmp_path / "it", "--iterations", "-5"), "--iterations"))
        cases.append((entry, command(entry, DEMO, tmp_path / "tr", "--trials", "0"), "--trials"))
        cases.append((entry, command(entry, DEMO, tmp_path / "jobs", "--jobs", "0"), "--jobs"))
    specific = {
        "swarm": [("--agent-processes", "0"), "--agent-processes"],
        "world": [("--command-timeout", "-1"), "--command-timeout"],
        "agents": [("--robots", "3-99"), "--robots"],
        "record": [("--flush-every", "x"), "--flush-every"],
    }
    if entry in specific:
        extra, keyword = specific[entry]
        cases.append((entry, command(entry, DEMO, tmp_path / "extra", *extra), keyword))
    problems = [p for p in (missing, *run_all(cases)) if p]
    assert not problems, "\n\n".join(problems)


def small_bag(path: Path) -> list:
    """A complete bag of the three-robot trial (inproc, 0.2 s); its rows."""
    from ephem_analysis.bags import BagWriter
    from ephem_bringup.engine import run_trial
    from ephem_core.config import load_experiment

    spec = load_experiment(THREE).spec("in_range", 0)
    with BagWriter(path, spec.to_dict()) as writer:
        return run_trial(spec, sinks=[writer])


@pytest.mark.subprocess
def test_unwritable_output_folders(tmp_path):
    a_file = tmp_path / "file"
    a_file.write_text("not a folder")
    run = tmp_path / "run"
    small_bag(run / "in_range_trial00")
    cases = [
        ("swarm", module("ephem_bringup.swarm", "--config", THREE, "--out", a_file / "out"), "--out"),
        ("record", module("ephem_analysis.record_main", "--config", THREE, "--out", a_file / "bag"), "cannot create"),
        ("sweep", module("ephem_bringup.sweep", THREE, "--out", a_file / "sweep"), "cannot create"),
        ("analyze", module("ephem_analysis.analyze_main", tmp_path / "nothing"), "no such run folder"),
        # A bag is never overwritten.
        ("record", module("ephem_analysis.record_main", "--config", THREE, "--out", run / "in_range_trial00"),
         "exists"),
        ("swarm", module("ephem_bringup.swarm", "--config", THREE, "--out", run), "already exists"),
    ]
    readonly = tmp_path / "readonly"
    readonly.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(readonly)],
                             capture_output=True).returncode == 0
    try:
        if mounted:
            cases += [
                ("swarm", module("ephem_bringup.swarm", "--config", THREE, "--out", readonly / "out"), "Read-only"),
                ("record", module("ephem_analysis.record_main", "--config", THREE, "--out", readonly / "bag"),
                 "Read-only"),
                ("sweep", module("ephem_bringup.sweep", THREE, "--out", readonly / "sweep"), "Read-only"),
            ]
        problems = run_all(cases)
    finally:
        if mounted:
            subprocess.run(["umount", str(readonly)], check=False)
    assert not problems, "\n\n".join(problems)
    assert read_bag(run / "in_range_trial00").complete  # the existing bag is untouched
    if not mounted:
        pytest.skip("read-only mount not permitted here (the other cases passed)")


def test_analyze_unwritable_output_folder(tmp_path):
    a_file = tmp_path / "file"
    a_file.write_text("not a folder")
    run = tmp_path / "run"
    small_bag(run / "in_range_trial00")
    problems = run_all([("analyze", module("ephem_analysis.analyze_main", run, "--out", a_file / "analysis"), "file")])
    assert not problems, "\n\n".join(problems)


@pytest.fixture
def small_disk(tmp_path):
    disk = tmp_path / "disk"
    disk.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=512k", "tmpfs", str(disk)], capture_output=True,
                          text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here ({done.stderr.strip()})")
    yield disk
    subprocess.run(["umount", "-l", str(disk)], check=False)


@pytest.mark.timeout(120)
def test_full_disk_during_recording(ros_domain, processes, tmp_path, small_disk):
    first = small_disk / "run" / "first"
    rows = small_bag(first)
    out = small_disk / "run"
    swarm = subprocess.run([str(a) for a in module("ephem_bringup.swarm", "--config", THREE, "--condition", "in_range",
                                                   "--iterations", "200000", "--out", out)],
                           capture_output=True, text=True, timeout=100)
    text = swarm.stdout + swarm.stderr
    assert swarm.returncode != 0, text
    assert "Traceback" not in text, text
    errors = [line for line in text.splitlines() if line.startswith("swarm:")]
    assert len(errors) == 1, text
    assert "recorder exited with 2" in errors[0], text
    log = (out / "recorder.log").read_text()
    assert "Traceback" not in log, log
    assert "Error occurred" not in log, log
    recorder_errors = [line for line in log.splitlines() if line.startswith("record:")]
    assert len(recorder_errors) == 1, log
    assert "disk full" in recorder_errors[0], log
    # What was recorded before is intact.
    assert read_bag(first).rows == rows
    # The cut bag reads up to its last flush after the documented recovery (here, off the full disk).
    copy = tmp_path / "in_range_trial00"
    shutil.copytree(out / "in_range_trial00", copy)
    recovered = subprocess.run([str(a) for a in module("ephem_analysis.analyze_main", "--recover", copy)],
                               capture_output=True, text=True, timeout=60)
    assert recovered.returncode == 0, recovered.stderr
    result = read_bag(copy)
    assert not result.complete
    assert result.steps > 200
    print(f"\nFULL DISK: swarm exit {swarm.returncode}: {errors[0]!r}; recorder: {recorder_errors[0]!r}; "
          f"recovered {result.steps} steps ({result.message_count} messages); earlier bag intact")
    assert re.search(r"recover", recorder_errors[0])


HOSTILE_ARGUMENTS = [  # issue 15: each was a traceback, a MemoryError or a hang
    ("agents", ("--robots", "0-100000000000"), "--robots"),
    ("agents", ("--barrier-timeout", "nan"), "--barrier-timeout"),
    ("world", ("--start-timeout", "nan"), "--start-timeout"),
    ("world", ("--command-timeout", "nan"), "--command-timeout"),
    ("world", ("--command-timeout", "inf"), "--command-timeout"),
    ("swarm", ("--command-timeout", "nan"), "--command-timeout"),
    ("record", ("--flush-every", "-1"), "--flush-every"),
    ("record", ("--flush-every", "0"), "--flush-every"),
]


@pytest.mark.timeout(120)
def test_hostile_arguments_fail_with_one_clear_line(tmp_path):
    cases = [(entry, command(entry, DEMO, tmp_path / f"{entry}{i}", *extra), keyword, 2)
             for i, (entry, extra, keyword) in enumerate(HOSTILE_ARGUMENTS)]
    long_name = tmp_path / ("x" * 300)
    cases.append(("swarm", module("ephem_bringup.swarm", "--config", DEMO, "--out", long_name), "--out", 2))
    cases.append(("record", module("ephem_analysis.record_main", "--config", DEMO, "--out", long_name), "--out", 2))
    problems = run_all(cases)
    assert not problems, "\n\n".join(problems)


# --------------------------------------------------------------------------
# Hostile config files (issue 15, "Bad inputs", the config-loading part): each one
# error line and exit 2, quickly, whatever --config or extends: points at.


def hostile_configs(tmp: Path) -> dict[str, tuple[Path, str]]:
    """name -> (path to give as --config, keyword of the expected error line)."""
    tmp.mkdir(parents=True, exist_ok=True)
    fifo = tmp / "fifo.yaml"
    os.mkfifo(fifo)  # nobody ever writes to it: opening it for reading would block
    files = {
        "extends_fifo": f"extends: {fifo}\n",
        "extends_zero": "extends: /dev/zero\n",
        "deep": "[" * 100_000 + "]" * 100_000 + "\n",
        "big": "# " + "x" * (2 << 20) + "\n",
        "laughs": "".join(f"l{i}: &l{i} [{', '.join([f'*l{i - 1}' if i else 'x'] * 10)}]\n" for i in range(7)),
    }
    cases = {"fifo": (fifo, "not a regular file (a FIFO)"), "dev_zero": (Path("/dev/zero"), "not a regular file"),
             "dev_urandom": (Path("/dev/urandom"), "not a regular file")}
    keywords = {"extends_fifo": "extends: " + str(fifo), "extends_zero": "extends: /dev/zero",
                "deep": "nested more than", "big": "too large", "laughs": "aliases are expanded"}
    for name, text in files.items():
        path = tmp / f"{name}.yaml"
        path.write_text(text)
        cases[name] = (path, keywords[name])
    return cases


@pytest.mark.timeout(900)
@pytest.mark.parametrize("entry", ENTRY_POINTS)
def test_hostile_config_files_fail_fast_with_one_line(entry, tmp_path):
    cases = [(entry, command(entry, path, tmp_path / name), keyword, 2)
             for name, (path, keyword) in hostile_configs(tmp_path / "files").items()]
    problems = run_all(cases)
    assert not problems, "\n\n".join(problems)


BAD_VALUES = {
    "nan": ("brain: {comm_range: .nan}", "brain.comm_range: must be a finite number"),
    "inf": ("world: {reach: .inf}", "world.reach: must be a finite number"),
    "minus_inf": ("brain: {avoid_distance: -.inf}", "brain.avoid_distance: must be a finite number"),
    "nan_in_list": ("world: {target_counts: [1, .nan, 1, 1]}", "world.target_counts[1]: must be an integer"),
    "dt_huge": ("world: {dt: 1e+300}", "world.dt: must be <= 1"),
    "dt_big": ("world: {dt: 1e+7}", "world.dt: must be <= 1"),
    "dt_tiny": ("world: {dt: 1e-12}", "world.dt: must be >= 0.0001"),
    "dt_nan": ("world: {dt: .nan}", "world.dt: must be a finite number"),
    "escaped": ("conditions: {'../../escaped': {}}", "'../../escaped' is not a valid condition name"),
    "slash": ("conditions: {'a/b': {}}", "'a/b' is not a valid condition name"),
    "dot": ("conditions: {'..': {}}", "'..' is not a valid condition name"),
}


def test_nan_inf_dt_and_path_like_condition_names_are_refused(tmp_path):
    """Every "> 0" check refuses NaN and infinities; dt has bounds; a condition never names a path."""
    from ephem_core.config import load_experiment
    from ephem_core.errors import ConfigError

    for name, (text, keyword) in BAD_VALUES.items():
        config = tmp_path / f"{name}.yaml"
        config.write_text(f"extends: {DEMO}\n{text}\n")
        with pytest.raises(ConfigError) as error:
            load_experiment(config)
        assert keyword in str(error.value), (name, str(error.value))
    for override in ("brain.comm_range=nan", "world.reach=inf", "brain.deliver_radius=-inf", "world.dt=1e300"):
        with pytest.raises(ConfigError, match="must be"):
            load_experiment(DEMO, [override])


@pytest.mark.timeout(120)
def test_an_escaping_condition_writes_nothing_outside_out(tmp_path):
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    config = work / "escape.yaml"
    config.write_text(f"extends: {DEMO}\ntrial: {{iterations: 100}}\nconditions: {{'../../escaped': {{}}}}\n")
    out = work / "out"
    cases = [("sweep", module("ephem_bringup.sweep", config, "--out", out, "--no-analysis"), "escaped", 2),
             ("swarm", module("ephem_bringup.swarm", "--config", config, "--out", out), "escaped", 2)]
    problems = run_all(cases)
    assert not problems, "\n\n".join(problems)
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == [
        Path("a"), Path("a/b"), Path("a/b/escape.yaml")]
