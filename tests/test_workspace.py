"""The workspace itself: the entry point of the main job, installed where
`ros2 run` looks, and the interface documentation matching the .msg files."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MSG_DIR = ROOT / "src" / "ephem_interfaces" / "msg"


def msg_fields(path: Path) -> list[tuple[str, str]]:
    """(type, name) of each field of a .msg file; constants left out."""
    fields = []
    for line in path.read_text().splitlines():
        parts = line.split("#", 1)[0].split()
        if len(parts) < 2 or "=" in parts[1]:  # blank, comment or constant
            continue
        fields.append((parts[0], parts[1]))
    return fields


def test_every_message_field_is_documented():
    doc = (ROOT / "docs" / "interfaces.md").read_text()
    sections = re.split(r"^### ", doc, flags=re.M)
    by_title = {s.split("\n", 1)[0].strip().strip("`"): s for s in sections[1:]}
    messages = sorted(MSG_DIR.glob("*.msg"))
    assert len(messages) == 11
    for msg in messages:
        section = by_title.get(msg.stem)
        assert section is not None, f"docs/interfaces.md has no '### {msg.stem}' section"
        fields = msg_fields(msg)
        if ("uint8[16]", "mac") in fields:
            # The authentication code is documented once, above the tables, for every message.
            assert fields[0] == ("uint8[16]", "mac"), f"{msg.stem}: mac must be the first field (a fixed CDR offset)"
            assert "starts with **`mac`** (`uint8[16]`)" in doc, "docs/interfaces.md does not describe `mac`"
            fields = fields[1:]
        for field_type, name in fields:
            row = re.compile(rf"^\|\s*`{re.escape(name)}`\s*\|\s*`{re.escape(field_type)}`\s*\|", re.M)
            assert row.search(section), f"{msg.stem}.{name} ({field_type}) is not in its table in docs/interfaces.md"


@pytest.mark.timeout(200)
def test_main_job_entry_point_runs(ros_domain, processes):
    script = ROOT / "install" / "ephem_agent" / "lib" / "ephem_agent" / "exchange_demo"
    assert script.is_file(), "exchange_demo is not installed under lib/ephem_agent (ros2 run's place)"
    demo = processes([str(ROOT / "scripts" / "run"), "exchange_demo", "--timeout", "90"], env=ros_domain.env)
    out, err = demo.communicate(timeout=150)  # bounds for a loaded machine, not a speed check
    assert demo.returncode == 0, f"stdout:\n{out}\nstderr:\n{err}"
    assert "parsed: 5 behaviours handling BLUE" in out
    assert "/knowledge/response [ephem_interfaces/msg/KnowledgeResponse]" in out


@pytest.mark.subprocess
def test_run_lists_entry_points():
    listing = subprocess.run([str(ROOT / "scripts" / "run")], capture_output=True, text=True, timeout=60)
    assert listing.returncode == 0, listing.stderr
    assert "exchange_demo" in listing.stdout


@pytest.mark.subprocess
def test_run_rejects_unknown_entry_point():
    result = subprocess.run(
        [str(ROOT / "scripts" / "run"), "no_such_entry_point"], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 2
    assert "no entry point 'no_such_entry_point'" in result.stderr


@pytest.mark.subprocess
def test_run_python_is_the_workspace_interpreter():
    """docs/performance.md and the benches say ``scripts/run python bench/<script>.py``."""
    result = subprocess.run(
        [str(ROOT / "scripts" / "run"), "python", "-c", "import sys, ephem_core, ephem_bringup; print(sys.prefix)"],
        capture_output=True, text=True, timeout=60,
    )
    assert result.returncode == 0, result.stderr
    assert Path(result.stdout.strip()).resolve() == (ROOT / ".venv").resolve()
