"""The functional core imports no ROS client library: it runs in-process and in unit tests.

Only the ROS shell may import rclpy or the generated messages when imported:
``*_node`` modules and ``ephem_core.ros``. Every other module of src/ (the
brain, the world, the analysis, the engine, the ``*_main`` entry points, which
import their node only once the arguments are checked) is found on disk and
must import without them.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
ROS_MODULES = ("rclpy", "rosidl_runtime_py", "ephem_interfaces", "geometry_msgs", "std_msgs", "rosgraph_msgs",
               "visualization_msgs")


def is_ros_shell(module: str) -> bool:
    return module.startswith("ephem_core.ros.") or module.rsplit(".", 1)[-1].endswith("_node")


def all_modules() -> list[str]:
    modules = []
    for path in sorted(SRC.glob("ephem_*/ephem_*/**/*.py")):
        parts = path.relative_to(SRC).with_suffix("").parts[1:]
        if parts[-1] == "__main__":
            continue  # runs the program when imported
        modules.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return modules


def test_the_rule_finds_the_shell_and_the_core():
    modules = all_modules()
    shell = [m for m in modules if is_ros_shell(m)]
    assert {"ephem_agent.agent_node", "ephem_world.world_node", "ephem_core.ros.qos"} <= set(shell)
    assert {"ephem_agent.brain", "ephem_world.world", "ephem_bringup.engine", "ephem_core.messages",
            "ephem_agent.agents_main"} <= set(modules) - set(shell)


@pytest.mark.subprocess
def test_core_modules_import_without_rclpy():
    core = [m for m in all_modules() if not is_ros_shell(m)]
    code = (
        "import importlib, sys\n"
        f"for name in {core!r}: importlib.import_module(name)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        f"{ROS_MODULES!r})\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
        timeout=120,
    )
    assert out.stdout.strip() == ""


def test_packages_are_layered():
    """core <- agent, world, analysis <- bringup: no import goes sideways or up, with no exception.

    ``ephem_core`` imports no other ephem package; agent, world and analysis
    import only core (and the generated messages); bringup may import all.
    """
    import ast

    root = SRC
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


def module_imports() -> dict[str, set[str]]:
    """Every module of src/ -> the ephem modules it imports, at its top or inside a function.

    ``from package import name`` counts as an import of ``package.name`` when that
    is a module, else of ``package``. Imports under ``if TYPE_CHECKING:`` run
    only for the type checker and are left out.
    """
    import ast

    modules = set(all_modules())
    graph: dict[str, set[str]] = {}
    for path in sorted(SRC.glob("ephem_*/ephem_*/**/*.py")):
        parts = path.relative_to(SRC).with_suffix("").parts[1:]
        if parts[-1] == "__main__":
            continue
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        package = name if parts[-1] == "__init__" else name.rsplit(".", 1)[0]
        tree = ast.parse(path.read_text())
        checking = {id(n) for block in ast.walk(tree) if isinstance(block, ast.If)
                    and "TYPE_CHECKING" in ast.unparse(block.test) for stmt in block.body for n in ast.walk(stmt)}
        targets: set[str] = set()
        for node in ast.walk(tree):
            if id(node) in checking:
                continue
            if isinstance(node, ast.Import):
                targets |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(anchor + ([base] if base else []))
                targets |= {f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names}
        graph[name] = {t for t in targets if t in modules and t != name}
    return graph


def import_circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(graph.get(node, ())):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            group = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.append(member)
                if member == node:
                    break
            if len(group) > 1:
                circles.append(sorted(group))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return circles


def test_the_circle_finder_finds_a_circle():
    assert import_circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert import_circles({"a": {"b"}, "b": set()}) == []


def test_no_module_imports_one_that_imports_it_back():
    """Directly or through others: a circle means two modules that are one concept, or a piece in the wrong one."""
    assert import_circles(module_imports()) == []
