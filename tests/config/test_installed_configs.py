"""``--config NAME`` finds the experiment files installed in share/ephem_bringup/config, as ros2 launch finds files."""

from __future__ import annotations

from pathlib import Path

import pytest

from ephem_core.cli import find_config

ROOT = Path(__file__).resolve().parents[2]


def test_a_name_finds_the_installed_config(tmp_path, monkeypatch):
    pytest.importorskip("ament_index_python")
    monkeypatch.chdir(tmp_path)  # no config/ here: only the install has it
    for name in ("demo", "demo.yaml"):
        found = Path(find_config(name))
        assert found.parent.parent.name == "ephem_bringup"
        assert found.parent.name == "config"
        assert found.read_text() == (ROOT / "config" / "demo.yaml").read_text()
    from ephem_core.config import load_experiment

    assert load_experiment(find_config("study")).name == "study"  # and what it extends is installed beside it


def test_a_path_that_exists_wins_and_an_unknown_name_is_left_for_its_reader(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "demo").write_text("trial: {iterations: 10}\n")
    assert find_config("demo") == "demo"
    assert find_config("no_such_experiment") == "no_such_experiment"
    assert find_config("sub/demo.yaml") == "sub/demo.yaml"  # a path is never looked up elsewhere


def test_the_entry_points_take_a_name(tmp_path, monkeypatch, capsys):
    pytest.importorskip("ament_index_python")
    from ephem_bringup.sweep import cli

    monkeypatch.chdir(tmp_path)
    assert cli.main(["demo", "--out", str(tmp_path / "run"), "--iterations", "50", "--no-analysis"]) == 0
    assert (tmp_path / "run" / "demo" / "demo_trial00" / "metadata.yaml").is_file()
