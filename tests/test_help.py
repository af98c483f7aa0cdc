"""Every entry point's --help: no RST markup, every option explained, and a default said where there is one."""

from __future__ import annotations

import argparse

import pytest
from cli_parsers import parser_of

# (entry point, module); each module's main(argv) parses its arguments before doing anything else.
ENTRY_POINTS = [
    ("analyze", "ephem_analysis.analyze_main"),
    ("record", "ephem_analysis.record_main"),
    ("view", "ephem_analysis.view_main"),
    ("world", "ephem_world.world_main"),
    ("agents", "ephem_agent.agents_main"),
    ("swarm", "ephem_bringup.swarm"),
]


def _parser(module: str, monkeypatch) -> argparse.ArgumentParser:
    """The parser a main builds, caught as it parses --help."""
    return parser_of(module, monkeypatch)


@pytest.mark.parametrize(("name", "module"), ENTRY_POINTS, ids=[e[0] for e in ENTRY_POINTS])
def test_help_explains_every_option_with_its_default(name, module, monkeypatch, capsys):
    parser = _parser(module, monkeypatch)
    text = capsys.readouterr().out
    assert text.startswith(f"usage: {name}")
    assert "``" not in text, text
    assert ":class:" not in text, text
    assert ":mod:" not in text, text
    for action in parser._actions:
        if "--help" in action.option_strings:
            continue
        option = action.option_strings[-1] if action.option_strings else action.dest
        assert action.help, f"{name} {option}: no help text"
        if action.default not in (None, False) and not action.required:
            assert "default" in action.help, f"{name} {option}: default {action.default!r} not said"


@pytest.mark.parametrize(("name", "module"), [e for e in ENTRY_POINTS if e[0] != "analyze"],
                         ids=[e[0] for e in ENTRY_POINTS if e[0] != "analyze"])
def test_the_trial_entry_points_say_how_to_start_a_trial_by_hand(name, module, monkeypatch, capsys):
    _parser(module, monkeypatch)
    text = " ".join(capsys.readouterr().out.split())
    assert "--ros-args" in text
    assert "EPHEM_TRIAL_KEY" in text
    assert "use_sim_time" in text
    assert "start record (first), agents" in text
    assert "then world (last)" in text
