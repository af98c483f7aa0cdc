"""Assembly of a robot's behaviour tree, per robot kind, in one place.

::

    robot_<i>            Selector (memory=False)
    ├── ask              Ask: notes unknown colours in sight, always fails
    ├── avoid            Avoid
    ├── hold             Hold: stands still while waiting (only with brain.wait_iterations > 0)
    ├── knowledge        Selector (memory=False): one subtree per colour known
    │   ├── handle_R     seq(sense, sel(deliver, fetch))   innate, then learned,
    │   └── ...                                            each in colour order
    └── walk             Walk

Learned subtrees are grafted into and pruned from ``knowledge`` by the brain,
between ticks only. :func:`build` turns a :class:`~ephem_agent.subtree.Node`
into live behaviours; it knows only the whitelisted types.
"""

from __future__ import annotations

from dataclasses import dataclass

import py_trees

from ephem_agent.behaviours import Ask, Avoid, Deliver, Fetch, Hold, Sense, Walk
from ephem_core.domain import KINDS, innate_colours
from ephem_core.messages import COLOUR_LETTERS
from ephem_agent.subtree import Node

__all__ = ["KINDS", "RobotTree", "build", "handler_name", "innate_colours", "robot_tree"]


def build(node: Node, namespace: str, name: str | None = None) -> py_trees.behaviour.Behaviour:
    """Live py_trees behaviours for a subtree description."""
    if node.kind in ("seq", "sel"):
        label = name or node.kind
        cls = py_trees.composites.Sequence if node.kind == "seq" else py_trees.composites.Selector
        behaviour = cls(label, memory=False)
        behaviour.add_children([build(child, namespace) for child in node.children])
        return behaviour
    p = dict(node.params)
    letter = COLOUR_LETTERS[int(p["colour"])]
    if node.kind == "sense":
        return Sense(f"sense_{letter}", namespace, int(p["colour"]))
    if node.kind == "deliver":
        return Deliver(f"deliver_{letter}", namespace, int(p["colour"]), p["x"], p["y"], p["radius"])
    if node.kind == "fetch":
        return Fetch(f"fetch_{letter}", namespace, int(p["colour"]), p["reach"])
    raise ValueError(f"no behaviour for {node.kind!r}")


def handler_name(colour: int) -> str:
    return f"handle_{COLOUR_LETTERS[colour]}"


@dataclass(frozen=True, slots=True)
class RobotTree:
    """A robot's tree, and the behaviours in it that its brain reaches for by name."""

    tree: py_trees.trees.BehaviourTree
    knowledge: py_trees.composites.Selector  # the colour subtrees' selector
    ask: Ask
    walk: Walk


def robot_tree(name: str, namespace: str, hold: bool = False) -> RobotTree:
    """The tree of a robot with no colour subtrees yet (``hold``: with Hold)."""
    knowledge = py_trees.composites.Selector("knowledge", memory=False)
    root = py_trees.composites.Selector(name, memory=False)
    waits = [Hold("hold", namespace)] if hold else []
    ask, avoid, walk = Ask("ask", namespace), Avoid("avoid", namespace), Walk("walk", namespace)
    root.add_children([ask, avoid, *waits, knowledge, walk])
    return RobotTree(py_trees.trees.BehaviourTree(root), knowledge, ask, walk)
