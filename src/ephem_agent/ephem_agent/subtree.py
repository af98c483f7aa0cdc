"""Subtree specifications: the data a robot's knowledge is made of.

A :class:`Node` is an immutable description of a behaviour-tree fragment:
the behaviour type, its parameters and its children. It is what the codec
serialises and parses and what :mod:`ephem_agent.trees` turns into live
py_trees behaviours. Keeping the description apart from the live behaviours
makes equality, hashing and property tests trivial.

``SCHEMA`` is the whitelist: the only behaviour types and parameters a
subtree received from a peer may contain. Robot-level behaviours (avoid,
ask, walk) are deliberately absent: a peer can only share foraging skills.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Literal

from ephem_core.arena import ArenaGeometry
from ephem_core.errors import SubtreeParseError
from ephem_core.messages import COLOUR_LETTERS

ParamValue = int | float  # colours are ints 0..3, distances floats

COMPOSITES = ("seq", "sel")

# Parameter kinds: "colour" (written R/G/Y/B) or ("float", min, max).
ParamKind = Literal["colour"] | tuple[Literal["float"], float, float]
COORD: ParamKind = ("float", -1.0e4, 1.0e4)
SCHEMA: dict[str, dict[str, ParamKind]] = {
    # SUCCESS when carrying a target of `colour`, or free and seeing one; else FAILURE.
    "sense": {"colour": "colour"},
    # Carrying `colour`: RUNNING while steering to (x, y), SUCCESS once the drop is
    # commanded within `radius` of it. FAILURE when not carrying that colour.
    "deliver": {"colour": "colour", "x": COORD, "y": COORD, "radius": ("float", 1.0e-3, 1.0e3)},
    # Free: RUNNING while steering to the nearest visible target of `colour`
    # (commanding a pick once within `reach`); FAILURE when carrying or none seen.
    "fetch": {"colour": "colour", "reach": ("float", 1.0e-3, 1.0e2)},
}


@dataclass(frozen=True, slots=True)
class Node:
    kind: str
    params: tuple[tuple[str, ParamValue], ...] = ()
    children: tuple[Node, ...] = ()

    def param(self, name: str) -> ParamValue:
        for key, value in self.params:
            if key == name:
                return value
        raise KeyError(name)

    def walk(self) -> Iterator[Node]:
        """This node and every node below it, depth first, in order."""
        yield self
        for child in self.children:
            yield from child.walk()


def leaf(kind: str, **params: ParamValue) -> Node:
    """A leaf with its parameters in canonical (sorted) order."""
    return Node(kind, tuple(sorted(params.items())))


def composite(kind: str, *children: Node) -> Node:
    return Node(kind, (), tuple(children))


def colour_handler(colour: int, zone_x: float, zone_y: float, radius: float, reach: float) -> Node:
    """The condition-action subtree that forages targets of one colour."""
    return composite(
        "seq",
        leaf("sense", colour=colour),
        composite(
            "sel",
            leaf("deliver", colour=colour, x=float(zone_x), y=float(zone_y), radius=float(radius)),
            leaf("fetch", colour=colour, reach=float(reach)),
        ),
    )


def handled_colour(node: Node) -> int:
    """The one colour a knowledge subtree handles.

    A knowledge subtree is a ``seq`` whose first child is ``sense`` and whose
    colour parameters all agree. Anything else is not knowledge of a colour.
    """
    if node.kind != "seq" or not node.children or node.children[0].kind != "sense":
        raise SubtreeParseError("a knowledge subtree must be seq(sense(...), ...)", 0)
    colours = {int(value) for n in node.walk() for key, value in n.params if key == "colour"}
    if len(colours) != 1:
        letters = "".join(sorted(COLOUR_LETTERS[c] for c in colours))
        raise SubtreeParseError(f"a knowledge subtree must handle one colour, found {letters!r}", 0)
    return colours.pop()


def subtree_hash(canonical: str) -> str:
    """Identity of a subtree: a hash of its canonical string."""
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()[:16]


def harm(node: Node, colour: int, arena: ArenaGeometry) -> str:
    """Why a well-formed knowledge subtree of ``colour`` would harm the robot that grafts it ("" if none).

    Checked against the asker's own world before grafting: every ``deliver``
    must aim inside the zone of its colour (a point at (10000, 10000) sends
    the robot away for good), and the subtree must be able to make progress:
    at least one ``fetch`` and one ``deliver`` of its colour (a bare
    ``seq(sense(colour=R))`` takes the colour's slot and freezes the robot).
    """
    kinds = {n.kind for n in node.walk()}
    if "fetch" not in kinds or "deliver" not in kinds:
        return "harmful subtree: no fetch and deliver, it cannot make progress"
    for n in node.walk():
        if n.kind == "deliver":
            x, y = float(n.param("x")), float(n.param("y"))
            if not arena.in_zone(colour, x, y):
                return f"harmful subtree: delivers to ({x:g}, {y:g}), outside the {COLOUR_LETTERS[colour]} zone"
    return ""
