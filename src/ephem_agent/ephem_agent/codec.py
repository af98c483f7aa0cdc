"""The subtree string: a canonical, versioned, human-readable wire format.

Grammar (docs/stringbt.md has the full EBNF and examples)::

    subtree = "ephem/1" " " node ;
    node    = name "(" [ item { "," item } ] ")" ;
    item    = node | param ;
    param   = name "=" value ;
    value   = colour | number ;

Composites (``seq``, ``sel``) take only child nodes; leaves take only
parameters. The canonical form has no spaces inside the tree, parameters
sorted by name, colours as letters and floats in Python's shortest
round-trip ``repr``; ``parse(serialize(t)) == t`` and ``serialize`` is
deterministic, so the string's hash identifies the tree.

The parser is a hand-written recursive descent over a bounded input: it
builds only what :data:`ephem_agent.subtree.SCHEMA` whitelists, never
evaluates or imports anything, and raises :class:`SubtreeParseError` with
the position of the first problem.
"""

from __future__ import annotations

import math
import re

from ephem_core.errors import SubtreeParseError
from ephem_core.messages import COLOUR_LETTERS
from ephem_agent.subtree import COMPOSITES, SCHEMA, Node, ParamKind, ParamValue

VERSION = "ephem/1"
MAX_LENGTH = 4096  # characters in a subtree string
MAX_DEPTH = 8  # nesting levels of nodes
MAX_NODES = 64  # behaviours in one subtree
MAX_NUMBER_LENGTH = 32  # characters in one numeric literal

_NAME = re.compile(r"[a-z][a-z_]{0,31}")
_NUMBER = re.compile(r"-?(?:0|[1-9][0-9]*)(?:\.[0-9]+)?(?:e[-+]?[0-9]+)?")


def serialize(node: Node) -> str:
    """The canonical string of a subtree."""
    return f"{VERSION} {_node_text(node)}"


def _node_text(node: Node) -> str:
    if node.kind in COMPOSITES:
        items = [_node_text(child) for child in node.children]
    else:
        items = [f"{key}={_value_text(key, node.kind, value)}" for key, value in sorted(node.params)]
    return f"{node.kind}({','.join(items)})"


def _value_text(key: str, kind: str, value: ParamValue) -> str:
    if SCHEMA.get(kind, {}).get(key) == "colour":
        return COLOUR_LETTERS[int(value)]
    # + 0.0 turns -0.0 into 0.0: the two compare equal, so they must print alike.
    return repr(float(value) + 0.0)


def parse(text: str | bytes) -> Node:
    """Parse a subtree string, or raise :class:`SubtreeParseError` saying what and where."""
    if isinstance(text, (bytes, bytearray)):
        if len(text) > MAX_LENGTH * 4:
            raise SubtreeParseError(f"string longer than {MAX_LENGTH} characters", MAX_LENGTH)
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError as error:
            raise SubtreeParseError("not valid UTF-8", error.start) from None
    if not isinstance(text, str):
        raise SubtreeParseError(f"expected a string, got {type(text).__name__}", 0)
    if len(text) > MAX_LENGTH:
        raise SubtreeParseError(f"string longer than {MAX_LENGTH} characters ({len(text)})", MAX_LENGTH)
    prefix = VERSION + " "
    if not text.startswith(prefix):
        if text.startswith(VERSION):
            after = text[len(VERSION) : len(VERSION) + 1] or "end of string"
            raise SubtreeParseError(f"expected ' ' after the version header, found {after!r}", len(VERSION))
        found = text.split(" ", 1)[0][:16]
        raise SubtreeParseError(f"expected version header {VERSION!r}, found {found!r}", 0)
    parser = _Parser(text, len(prefix))
    node = parser.node(depth=1)
    if parser.pos != len(text):
        raise SubtreeParseError("unexpected text after the tree", parser.pos)
    # A short literal can print longer in canonical form (1e4 -> 10000.0); the
    # tree must stay representable, or whoever accepts it could not pass it on.
    canonical = len(serialize(node))
    if canonical > MAX_LENGTH:
        raise SubtreeParseError(f"canonical form longer than {MAX_LENGTH} characters ({canonical})", len(prefix))
    return node


class _Parser:
    def __init__(self, text: str, pos: int):
        self.text = text
        self.pos = pos
        self.nodes = 0

    def fail(self, message: str, pos: int | None = None) -> SubtreeParseError:
        return SubtreeParseError(message, self.pos if pos is None else pos)

    def expect(self, char: str) -> None:
        if self.pos >= len(self.text):
            raise self.fail(f"expected {char!r}, found end of string")
        if self.text[self.pos] != char:
            raise self.fail(f"expected {char!r}, found {self.text[self.pos]!r}")
        self.pos += 1

    def name(self) -> str:
        match = _NAME.match(self.text, self.pos)
        if match is None:
            found = self.text[self.pos : self.pos + 1] or "end of string"
            raise self.fail(f"expected a behaviour or parameter name, found {found!r}")
        self.pos = match.end()
        return match.group()

    def node(self, depth: int) -> Node:
        if depth > MAX_DEPTH:
            raise self.fail(f"tree deeper than {MAX_DEPTH} levels")
        self.nodes += 1
        if self.nodes > MAX_NODES:
            raise self.fail(f"more than {MAX_NODES} behaviours")
        start = self.pos
        kind = self.name()
        if kind not in COMPOSITES and kind not in SCHEMA:
            raise self.fail(f"unknown behaviour {kind!r}", start)
        self.expect("(")
        if kind in COMPOSITES:
            children = self.children(depth)
            if not children:
                raise self.fail(f"composite {kind!r} needs at least one child", start)
            return Node(kind, (), tuple(children))
        return Node(kind, self.params(kind, start), ())

    def children(self, depth: int) -> list[Node]:
        children: list[Node] = []
        if self.peek() == ")":
            self.pos += 1
            return children
        while True:
            children.append(self.node(depth + 1))
            if self.peek() == ",":
                self.pos += 1
                continue
            self.expect(")")
            return children

    def params(self, kind: str, start: int) -> tuple[tuple[str, ParamValue], ...]:
        schema = SCHEMA[kind]
        values: dict[str, ParamValue] = {}
        if self.peek() == ")":
            self.pos += 1
        else:
            while True:
                key_pos = self.pos
                key = self.name()
                if key not in schema:
                    raise self.fail(f"unknown parameter {key!r} for {kind!r}", key_pos)
                if key in values:
                    raise self.fail(f"parameter {key!r} given twice", key_pos)
                self.expect("=")
                values[key] = self.value(kind, key, schema[key])
                if self.peek() == ",":
                    self.pos += 1
                    continue
                self.expect(")")
                break
        missing = [key for key in schema if key not in values]
        if missing:
            raise self.fail(f"{kind!r} is missing parameter {missing[0]!r}", start)
        return tuple(sorted(values.items()))

    def value(self, kind: str, key: str, spec: ParamKind) -> ParamValue:
        pos = self.pos
        if spec == "colour":
            char = self.text[pos : pos + 1]
            index = COLOUR_LETTERS.find(char) if char else -1
            if index < 0:
                raise self.fail(f"{kind}.{key}: expected a colour R, G, Y or B, found {char or 'end'!r}")
            self.pos += 1
            return index
        match = _NUMBER.match(self.text, pos)
        if match is None:
            found = self.text[pos : pos + 8] or "end of string"
            raise self.fail(f"{kind}.{key}: expected a number, found {found!r}")
        literal = match.group()
        if len(literal) > MAX_NUMBER_LENGTH:
            raise self.fail(f"{kind}.{key}: number longer than {MAX_NUMBER_LENGTH} characters")
        number = float(literal)
        _, low, high = spec
        if not math.isfinite(number) or not low <= number <= high:
            raise self.fail(f"{kind}.{key}: {literal} is outside [{low}, {high}]")
        self.pos = match.end()
        return number

    def peek(self) -> str:
        return self.text[self.pos : self.pos + 1]
