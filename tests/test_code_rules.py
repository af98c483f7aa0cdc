"""Rules of the code base that no single feature test would notice breaking (issue 12).

- every Python package passes ``mypy --strict`` (mypy.ini), and CI lints before it tests;
- every function under src/ is shorter than 60 lines (ruff's C901 bounds its complexity at 12,
  ruff.toml); a module holds one concept, whatever its length.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MAX_FUNCTION_LINES = 60
PACKAGES_TYPED = ["ephem_core", "ephem_agent", "ephem_world", "ephem_analysis", "ephem_bringup"]


def test_ci_lints_then_tests():
    lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()
             if line.strip() and not line.lstrip().startswith("#")]
    commands = [line for line in lines if "make " in line]
    assert commands == ["make lint", "exec make test"]
    lint = (ROOT / "Makefile").read_text().split("\nlint:\n", 1)[1].split("\n\n", 1)[0]
    assert "ruff check ." in lint
    assert "mypy --strict " + " ".join(f"-p {p}" for p in PACKAGES_TYPED) in lint


@pytest.mark.subprocess
@pytest.mark.slow
def test_every_package_passes_mypy_strict():
    command = [sys.executable, "-m", "mypy", "--strict", *(f"-p{p}" for p in PACKAGES_TYPED)]
    out = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr


def long_functions(root: Path) -> dict[str, int]:
    """``path:line name`` -> length in lines, for every function of 60 lines or more under ``root``."""
    import ast

    long = {}
    for path in sorted(root.rglob("*.py")):
        if any(part in ("build", "install", "static") for part in path.parts):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1  # type: ignore[operator]
                if lines >= MAX_FUNCTION_LINES:
                    long[f"{path.relative_to(root).as_posix()}:{node.lineno} {node.name}"] = lines
    return long


def test_the_length_rule_finds_a_long_function(tmp_path):
    body = "".join(f"    x{i} = {i}\n" for i in range(MAX_FUNCTION_LINES))
    (tmp_path / "m.py").write_text(f"def short():\n    return 1\n\n\ndef long():\n{body}")
    assert long_functions(tmp_path) == {"m.py:5 long": MAX_FUNCTION_LINES + 1}


def test_no_function_of_60_lines_or_more():
    long = long_functions(ROOT / "src")
    assert long == {}, f"split these along their seams (under {MAX_FUNCTION_LINES} lines each): {long}"


# Every package's __init__ names its public API.
PACKAGES = ["ephem_core", "ephem_core.config", "ephem_core.ros", "ephem_agent", "ephem_world", "ephem_analysis", "ephem_analysis.bags",
            "ephem_analysis.report", "ephem_bringup", "ephem_bringup.sweep"]


@pytest.mark.parametrize("package", PACKAGES)
def test_package_exports_its_public_api(package):
    import importlib

    module = importlib.import_module(package)
    names = getattr(module, "__all__", None)
    assert names, f"{package}/__init__.py has no __all__"
    assert len(names) == len(set(names)), f"{package}.__all__ names something twice"
    for name in names:
        try:
            value = getattr(module, name)
        except AttributeError:
            value = importlib.import_module(f"{package}.{name}")  # a submodule
        assert value is not None


@pytest.mark.parametrize("package", ["ephem_core", "ephem_core.ros"])
def test_a_package_of_modules_exports_every_module(package):
    """ephem_core's public API is its modules: every one of them is in ``__all__``."""
    import importlib

    folder = ROOT / "src" / "ephem_core" / Path(*package.split("."))
    modules = sorted(p.stem for p in folder.glob("*.py") if p.stem != "__init__")
    modules += sorted(p.name for p in folder.iterdir() if (p / "__init__.py").is_file())
    assert sorted(importlib.import_module(package).__all__) == sorted(modules)


@pytest.mark.subprocess
def test_importing_a_package_imports_none_of_its_modules():
    """``import ephem_agent.codec`` must not pay for the brain: the exports resolve on first use."""
    code = ("import sys, ephem_agent, ephem_world, ephem_analysis, ephem_bringup\n"
            "print(sorted(m for m in sys.modules if m.startswith(('ephem_agent.', 'ephem_world.', 'ephem_analysis.',\n"
            "                                                        'ephem_bringup.'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60)
    assert out.stdout.strip() == "[]"


def test_no_name_shadows_a_builtin():
    """A module-level class or function named like a builtin (``ReferenceError`` was one) hides it."""
    import ast
    import builtins

    shadowing = []
    for path in sorted((ROOT / "src").rglob("*.py")):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, (ast.ClassDef, ast.FunctionDef)) and hasattr(builtins, node.name):
                shadowing.append(f"{path.relative_to(ROOT)}: {node.name}")
    assert shadowing == []


def test_a_bad_reference_log_is_an_ephem_error(tmp_path):
    from ephem_analysis.reference import parse_reference_csv
    from ephem_core.errors import EphemError, ReferenceDataError

    bad = tmp_path / "X_Tr_1.csv"
    bad.write_text("Step,Something\n1,2\n")
    with pytest.raises(ReferenceDataError, match="X_Tr_1.csv:1: header must start with 'Iteration'") as caught:
        parse_reference_csv(bad)
    assert isinstance(caught.value, EphemError)


def test_only_the_agent_node_names_the_tree_topic():
    """The tree's display text is for people: knowledge is read from KnowledgeState, never parsed from text."""
    users = sorted(path.relative_to(ROOT / "src").as_posix() for path in (ROOT / "src").rglob("*.py")
                   if "topics.tree(" in path.read_text())
    assert users == ["ephem_agent/ephem_agent/agent_node.py"]


def private_reads(source: str) -> list[str]:
    """``line: expression`` for every ``x._name`` read of an object other than ``self``/``cls`` (dunders aside)."""
    import ast

    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            owner = node.value.id if isinstance(node.value, ast.Name) else None
            if owner not in ("self", "cls"):
                found.append(f"{node.lineno}: {ast.unparse(node)}")
    return found


def test_private_reads_are_found():
    assert private_reads("clock._time_source.attach_clock(c)\nself._x = 1\nx.__class__") == ["1: clock._time_source"]


def test_the_ros_shell_reads_no_private_attribute():
    """rclpy's private attributes change between releases unannounced (issue 24, defect 11: a node's clock
    reached through ``_time_source``). The modules that import rclpy use its public API only."""
    sources = {str(path.relative_to(ROOT)): path.read_text() for path in sorted((ROOT / "src").rglob("*.py"))}
    shell = {name: text for name, text in sources.items() if "import rclpy" in text or "from rclpy" in text}
    assert len(shell) > 10
    found = {name: reads for name, text in shell.items() if (reads := private_reads(text))}
    assert found == {}
