"""The functional core imports no ROS client library: it runs in-process and in unit tests.

Only the ROS shell (``*_node``, ``*_main``, ``ros_*`` modules) may import
rclpy or the generated messages.
"""

import os
import subprocess
import sys

CORE = [
    "ephem_agent.brain", "ephem_agent.codec", "ephem_agent.memory", "ephem_agent.trees",
    "ephem_agent.behaviours", "ephem_agent.fast_tick", "ephem_agent.experiment", "ephem_agent.seeding",
    "ephem_world.config", "ephem_world.grid", "ephem_world.world", "ephem_world.lockstep",
    "ephem_world.engine", "ephem_world.experiment",
    "ephem_analysis.metrics",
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
    """ephem_agent <- ephem_analysis <- ephem_world: no import goes up the stack.

    The world's engine and sweep use the analysis (metrics, bag writer), as
    BRIEF section 3 places them; so the analysis, recorder and viewer must not
    need the world package, or the packages would depend on each other.
    """
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "src"
    forbidden = {"ephem_agent": ("ephem_world", "ephem_analysis"), "ephem_analysis": ("ephem_world",)}
    offenders = []
    for package, banned in forbidden.items():
        for path in sorted((root / package / package).glob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                    [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
                offenders += [f"{path.name}: {n}" for n in names if n.split(".")[0] in banned]
    # The one exception: `agents` runs the world's config checks when the
    # world package is installed (guarded by ImportError), so a bad world
    # section fails every process at start, not only the world.
    assert offenders == ["agents_main.py: ephem_world.experiment"]
