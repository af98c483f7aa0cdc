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
