"""Every Python dependency a package imports is declared in its package.xml, with its rosdep key."""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("ephem_core", "ephem_agent", "ephem_world", "ephem_analysis", "ephem_bringup")
# import name -> rosdep key (ROS packages are their own key)
ROSDEP = {
    "numpy": "python3-numpy", "yaml": "python3-yaml", "scipy": "python3-scipy", "pandas": "python3-pandas",
    "matplotlib": "python3-matplotlib", "dask": "python3-dask", "distributed": "python3-distributed",
    "pyarrow": "python3-pyarrow-pip", "mcap": "python3-mcap-pip", "rosbags": "python3-rosbags-pip",
    "py_trees": "py_trees", "PIL": "python3-pil",
}
ROS_PACKAGES = ("rclpy", "rcl_interfaces", "ament_index_python", "launch", "launch_ros", "ephem_")
# Imported by a library rather than by our code: pandas writes Parquet through pyarrow.
INDIRECT = {"ephem_analysis": {"pyarrow"}}


def imported_modules(package: str) -> set[str]:
    """Top-level modules the package's sources import (lazy imports inside functions too), stdlib aside."""
    found: set[str] = set()
    for path in (ROOT / "src" / package).rglob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                found |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                found.add(node.module.split(".")[0])
    # _typeshed: the type checker's stdlib stubs, imported only under TYPE_CHECKING (never at run time).
    return {m for m in found if m not in sys.stdlib_module_names and m not in ("setuptools", "_typeshed")}


def rosdep_key(module: str) -> str:
    if module in ROSDEP:
        return ROSDEP[module]
    if module.endswith("_msgs") or module.startswith(ROS_PACKAGES):
        return module
    raise AssertionError(f"{module}: no rosdep key known; add it to ROSDEP and to the package.xml")


def declared(package: str) -> set[str]:
    root = ET.parse(ROOT / "src" / package / "package.xml").getroot()
    return {e.text or "" for tag in ("depend", "exec_depend") for e in root.iter(tag)}


@pytest.mark.parametrize("package", PACKAGES)
def test_every_import_is_a_declared_dependency(package):
    needed = {rosdep_key(m) for m in imported_modules(package) | INDIRECT.get(package, set()) if m != package}
    missing = sorted(needed - declared(package))
    assert not missing, f"{package}/package.xml does not declare {missing}"


def test_the_scan_sees_lazy_imports():
    assert {"pandas", "scipy", "mcap", "matplotlib"} <= imported_modules("ephem_analysis")
    assert "distributed" in imported_modules("ephem_bringup")
