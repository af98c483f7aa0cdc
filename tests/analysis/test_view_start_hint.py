"""The live viewer says what to start, and on which domain, on the console and on its page."""

from __future__ import annotations

import shlex
from pathlib import Path

from analysis_helpers import DEMO, ROOT

from ephem_analysis import view_main
from ephem_core.cli import load_trial


def _swarm_parser(monkeypatch):
    import argparse

    import pytest

    from ephem_bringup import swarm

    caught = []
    original = argparse.ArgumentParser.parse_args
    monkeypatch.setattr(argparse.ArgumentParser, "parse_args",
                        lambda self, *a, **k: caught.append(self) or original(self, *a, **k))
    with pytest.raises(SystemExit):
        swarm.main(["--help"])
    monkeypatch.undo()
    return caught[0]


def test_the_hint_names_the_command_and_the_domain(monkeypatch, capsys):
    args = view_main.build_parser().parse_args(["--config", str(DEMO), "--trial", "2", "--set",
                                                "brain.comm_range=2.0"])
    spec = load_trial(args)
    hint = view_main.start_hint(args, spec, "42")
    assert "(ROS_DOMAIN_ID=42)" in hint
    command = shlex.split(hint.split(": ", 1)[1].split(";")[0])
    assert command[:1] == ["swarm"]
    assert command[command.index("--trial") + 1] == "2"
    assert command[command.index("--condition") + 1] == "demo"
    assert "brain.comm_range=2.0" in command
    _swarm_parser(monkeypatch).parse_args(command[1:])  # a command swarm takes as it is
    capsys.readouterr()
    assert "ROS_DOMAIN_ID unset (domain 0)" in view_main.start_hint(args, spec, None)
    assert "EPHEM_TRIAL_KEY" in hint


def test_the_page_shows_the_hint_while_waiting():
    script = (ROOT / "src" / "ephem_analysis" / "ephem_analysis" / "static" / "view.js").read_text()
    assert "state.meta.start_hint" in script
    assert "waiting for the trial" in script
    assert Path(view_main.__file__).read_text().count('meta["start_hint"] = hint') == 1
