"""launch/ files: every executable, option, launch argument and config they name exists.

``launch`` is not on PyPI, so the files are read with ``ast`` here; on a ROS
install ``ros2 launch ephem_bringup swarm.launch.py`` runs them.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
from cli_parsers import parser_of

from ephem_core.cli import find_config

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = sorted((ROOT / "src" / "ephem_bringup" / "launch").glob("*.launch.py"))


def console_scripts(package: str) -> dict[str, str]:
    """executable -> module of a package's setup.py."""
    text = (ROOT / "src" / package / "setup.py").read_text()
    return dict(re.findall(r'"(\w+) = ([\w.]+):\w+"', text))


def options_of(module: str, monkeypatch) -> set[str]:
    return {o for action in parser_of(module, monkeypatch)._actions for o in action.option_strings}


def nodes(tree: ast.AST) -> list[tuple[str, str, set[str]]]:
    """(package, executable, options in its arguments) of every Node(...) call."""
    found = []
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "Node":
            keywords = {k.arg: k.value for k in call.keywords}
            options = {c.value for c in ast.walk(keywords["arguments"])
                       if isinstance(c, ast.Constant) and isinstance(c.value, str) and c.value.startswith("--")}
            found.append((keywords["package"].value, keywords["executable"].value, options))
    return found


def test_there_is_a_launch_file_for_swarms_layout_and_setup_installs_it():
    assert [p.name for p in LAUNCH] == ["swarm.launch.py"]
    assert 'glob("launch/*.launch.py")' in (ROOT / "src" / "ephem_bringup" / "setup.py").read_text()


@pytest.mark.parametrize("path", LAUNCH, ids=[p.name for p in LAUNCH])
def test_every_executable_and_option_named_exists(path, monkeypatch):
    tree = ast.parse(path.read_text())
    found = nodes(tree)
    assert {(p, e) for p, e, _ in found} == {("ephem_analysis", "record"), ("ephem_agent", "agents"),
                                             ("ephem_world", "world")}
    trial_options = {"--config", "--trial", "--condition", "--iterations"}
    for package, executable, options in found:
        scripts = console_scripts(package)
        assert executable in scripts, f"{path.name}: {package} has no executable {executable}"
        known = options_of(scripts[executable], monkeypatch)
        unknown = (options | trial_options) - known
        assert not unknown, f"{path.name}: {executable} has no option {sorted(unknown)}"


@pytest.mark.parametrize("path", LAUNCH, ids=[p.name for p in LAUNCH])
def test_every_launch_argument_used_is_declared_and_the_default_config_exists(path):
    tree = ast.parse(path.read_text())
    declared = next(ast.literal_eval(node.value) for node in ast.walk(tree)
                    if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "ARGUMENTS")
    used = {c.args[0].value for c in ast.walk(tree) if isinstance(c, ast.Call)
            and getattr(c.func, "id", None) == "LaunchConfiguration" and isinstance(c.args[0], ast.Constant)}
    assert used <= set(declared)
    assert "config" in used
    config = declared["config"][0]
    assert Path(find_config(config)).is_file() or (ROOT / "config" / f"{config}.yaml").is_file()
    from ephem_core.config import load_experiment

    load_experiment(ROOT / "config" / f"{config}.yaml")  # the default names a valid experiment
