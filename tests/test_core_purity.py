"""The functional core imports no ROS client library: it runs in-process and in unit tests.

Only the ROS shell (``*_node``, ``*_main`` modules and ``ephem_core.ros``) may
import rclpy or the generated messages.
"""

import os
import subprocess
import sys

CORE = [
    "ephem_agent.brain", "ephem_agent.codec", "ephem_agent.memory", "ephem_agent.trees",
    "ephem_agent.behaviours", "ephem_agent.fast_tick", "ephem_core.config.experiment", "ephem_core.seeding",
    "ephem_core.config.world", "ephem_world.grid", "ephem_world.world", "ephem_world.lockstep",
    "ephem_bringup.engine", "ephem_core.config.trial",
    "ephem_analysis.metrics", "ephem_core.domain", "ephem_core.messages", "ephem_core.arena",
    "ephem_core.palette", "ephem_core.errors", "ephem_core.topics", "ephem_core.cli", "ephem_core.config.brain",
    "ephem_core.batch", "ephem_world.sensing",
]


def test_core_modules_import_without_rclpy():
    code = (
        "import importlib, sys\n"
        f"for name in {CORE!r}: importlib.import_module(name)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('rclpy', 'rosidl_runtime_py', 'ephem_interfaces'))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
        timeout=60,
    )
    assert out.stdout.strip() == ""


def test_packages_are_layered():
    """core <- agent, world, analysis <- bringup: no import goes sideways or up, with no exception.

    ``ephem_core`` imports no other ephem package; agent, world and analysis
    import only core (and the generated messages); bringup may import all.
    """
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "src"
    allowed = {
        "ephem_core": {"ephem_core", "ephem_interfaces"},
        "ephem_agent": {"ephem_agent", "ephem_core", "ephem_interfaces"},
        "ephem_world": {"ephem_world", "ephem_core", "ephem_interfaces"},
        "ephem_analysis": {"ephem_analysis", "ephem_core", "ephem_interfaces"},
    }
    offenders = []
    for package, ok in allowed.items():
        for path in sorted((root / package / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                    [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else [])
                offenders += [f"{path.relative_to(root)}: {n}" for n in names
                              if n.startswith("ephem_") and n.split(".")[0] not in ok]
    assert offenders == []
