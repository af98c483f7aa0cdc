"""Fuzzing the parser: mutated, random and hostile strings.

For every input, ``parse`` either returns a tree that is valid (checked here
independently of the parser: whitelisted kinds, exact parameter sets, values
in range, limits) and that re-serialises to a canonical string, or raises
``SubtreeParseError`` with a specific message (one of the documented forms)
and a position inside the input. Nothing else may escape.

All randomness is seeded, so the test is deterministic.
"""

from __future__ import annotations

import builtins
import contextlib
import importlib
import math
import random
import re
import sys

import pytest

from agent_helpers import handler_string
from ephem_agent.codec import MAX_DEPTH, MAX_LENGTH, MAX_NODES, MAX_NUMBER_LENGTH, VERSION, parse, serialize
from ephem_core.errors import SubtreeParseError
from ephem_core.messages import COLOURS
from ephem_agent.subtree import COMPOSITES, SCHEMA, Node, composite, leaf

# Every message the parser may give, as documented in docs/stringbt.md.
KINDS = "|".join(SCHEMA)
MESSAGES = [re.compile(p, re.DOTALL) for p in (
    r"expected a string, got \w+",
    r"not valid UTF-8",
    rf"string longer than {MAX_LENGTH} characters( \(\d+\))?",
    rf"expected version header '{VERSION}', found .*",
    r"expected ' ' after the version header, found .+",
    r"unexpected text after the tree",
    rf"canonical form longer than {MAX_LENGTH} characters \(\d+\)",
    r"expected '[(),=]', found .+",
    r"expected a behaviour or parameter name, found .+",
    rf"tree deeper than {MAX_DEPTH} levels",
    rf"more than {MAX_NODES} behaviours",
    r"unknown behaviour '[a-z_]+'",
    r"composite '(seq|sel)' needs at least one child",
    rf"unknown parameter '[a-z_]+' for '({KINDS})'",
    r"parameter '[a-z_]+' given twice",
    rf"'({KINDS})' is missing parameter '[a-z_]+'",
    rf"({KINDS})\.[a-z_]+: expected a colour R, G, Y or B, found .+",
    rf"({KINDS})\.[a-z_]+: expected a number, found .+",
    rf"({KINDS})\.[a-z_]+: number longer than {MAX_NUMBER_LENGTH} characters",
    rf"({KINDS})\.[a-z_]+: \S+ is outside \[\S+, \S+\]",
)]


def check_valid(node: Node, depth: int = 1) -> int:
    """Independent validity check of an accepted tree; returns its node count."""
    assert isinstance(node, Node)
    assert depth <= MAX_DEPTH
    if node.kind in COMPOSITES:
        assert node.params == ()
        assert len(node.children) >= 1
        return 1 + sum(check_valid(child, depth + 1) for child in node.children)
    assert node.kind in SCHEMA, node.kind
    assert node.children == ()
    schema = SCHEMA[node.kind]
    assert [k for k, _ in node.params] == sorted(schema)
    for key, value in node.params:
        spec = schema[key]
        if spec == "colour":
            assert type(value) is int
            assert value in COLOURS
        else:
            _, low, high = spec
            assert type(value) is float
            assert math.isfinite(value)
            assert low <= value <= high
    return 1


def check_refusal(error: SubtreeParseError, text) -> None:
    """A refusal names one of the known reasons and a position inside the text."""
    assert error.reason
    assert isinstance(error.reason, str)
    assert any(p.fullmatch(error.reason) for p in MESSAGES), f"unspecific message {error.reason!r} for {text!r:.200}"
    assert isinstance(error.position, int)
    if isinstance(text, (str, bytes, bytearray)):
        assert 0 <= error.position <= len(text), (error.position, len(text))
    assert str(error) == f"{error.reason} (at position {error.position})"


def check(text) -> Node | SubtreeParseError:
    """Parse ``text`` and check whichever outcome; any other exception fails the test."""
    try:
        node = parse(text)
    except SubtreeParseError as error:
        check_refusal(error, text)
        return error
    assert check_valid(node) <= MAX_NODES
    canonical = serialize(node)
    assert len(canonical) <= MAX_LENGTH
    again = parse(canonical)
    assert again == node
    assert serialize(again) == canonical
    return node


# ------------------------------------------------------------------ seeds and mutations


def seed_strings() -> list[str]:
    """Valid strings covering every node type and parameter."""
    seeds = [handler_string(c) for c in COLOURS]
    seeds.append(serialize(composite(
        "sel",
        composite("seq", leaf("sense", colour=1), leaf("fetch", colour=1, reach=1e-3)),
        leaf("deliver", colour=2, radius=1e3, x=-1e4, y=1e-05),
        composite("seq", composite("sel", leaf("sense", colour=3))),
    )))
    seeds.append("ephem/1 fetch(reach=100,colour=G)")  # non-canonical but valid
    seeds.append("ephem/1 deliver(y=1e4,x=-0.5e-3,colour=B,radius=12.50)")
    for s in seeds:
        parse(s)
    return seeds


ALPHABET = "ephm/1 seqlsnrdivtcfuoa(),=RGYB0123456789.-+e_x\x00\t\n\u0455\uff08\u00e9\U0001f600"


def mutate_text(rng: random.Random, text: str) -> str:
    chars = list(text)
    for _ in range(rng.randint(1, 3)):
        op = rng.randrange(6)
        i = rng.randrange(len(chars) + 1)
        if op == 5 and chars:  # replace like with like: often still valid, sometimes out of range
            j = min(i, len(chars) - 1)
            for group in ("0123456789", "RGYB", "+-", "(),"):
                if chars[j] in group:
                    chars[j] = rng.choice(group)
        elif op == 0 and chars:  # replace a character
            chars[min(i, len(chars) - 1)] = rng.choice(ALPHABET)
        elif op == 1:  # insert
            chars[i:i] = rng.choice(ALPHABET) * rng.choice((1, 1, 1, 2, 10))
        elif op == 2 and chars:  # delete a span
            del chars[i : i + rng.randint(1, 4)]
        elif op == 3:  # truncate
            chars = chars[:i]
        else:  # duplicate a span
            j = rng.randrange(len(chars) + 1)
            a, b = sorted((i, j))
            at = rng.randrange(len(chars) + 1)
            chars[at:at] = chars[a:b]
    return "".join(chars)


def mutate_bytes(rng: random.Random, text: str) -> bytes:
    data = bytearray(text.encode("utf-8"))
    for _ in range(rng.randint(1, 3)):
        op = rng.randrange(4)
        i = rng.randrange(len(data) + 1)
        if op == 0 and data:  # flip one bit
            data[min(i, len(data) - 1)] ^= 1 << rng.randrange(8)
        elif op == 1:  # insert a random byte
            data[i:i] = bytes([rng.randrange(256)])
        elif op == 2 and data:  # delete a byte
            del data[min(i, len(data) - 1)]
        else:  # truncate
            data = data[:i]
    return bytes(data)


def test_mutated_and_random_strings():
    rng = random.Random(20220415)
    seeds = seed_strings()
    accepted = rejected = 0
    reasons: set[str] = set()
    cases = []
    for _ in range(8000):
        cases.append(mutate_text(rng, rng.choice(seeds)))
    for _ in range(4000):
        cases.append(mutate_bytes(rng, rng.choice(seeds)))
    for _ in range(1000):  # random strings over the grammar's alphabet, with and without the header
        body = "".join(rng.choice(ALPHABET) for _ in range(rng.randrange(60)))
        cases.append(body if rng.random() < 0.3 else f"{VERSION} {body}")
    for _ in range(1000):  # random code points and random bytes
        cases.append("".join(chr(rng.randrange(0x110000)) for _ in range(rng.randrange(40))))
        cases.append(bytes(rng.randrange(256) for _ in range(rng.randrange(40))))
    assert len(cases) >= 10_000 + 3000

    for text in cases:
        outcome = check(text)
        if isinstance(outcome, SubtreeParseError):
            rejected += 1
            reasons.add(outcome.reason.split(":")[0].split(" '")[0][:24])
        else:
            accepted += 1
    # Both outcomes are exercised, and many different problems are found.
    assert accepted > 200
    assert rejected > 10_000
    assert len(reasons) >= 15, sorted(reasons)


# ------------------------------------------------------------------ hostile strings

R = "sense(colour=R)"
HOSTILE = {
    # deep nesting
    "nest-1000-closed": (VERSION + " " + "seq(" * 1000 + R + ")" * 1000, r"string longer than 4096", MAX_LENGTH),
    "nest-1000-open": (VERSION + " " + "seq(" * 1000, r"tree deeper than 8 levels", 8 + 4 * MAX_DEPTH),
    "nest-parens": (VERSION + " " + "(" * 1000, r"expected a behaviour or parameter name, found '\('", 8),
    "nest-9": (VERSION + " " + "sel(" * 9 + R + ")" * 9, r"tree deeper than 8 levels", 8 + 4 * MAX_DEPTH),
    "many-nodes": (f"{VERSION} sel({','.join([R] * 200)})", r"more than 64 behaviours", 8 + 4 + 16 * 63),
    # huge and odd numbers
    "1e309": (f"{VERSION} deliver(colour=R,radius=1.0,x=1e309,y=0.0)", r"deliver.x: 1e309 is outside \[-10000.0, 10000.0\]", 38),
    "-1e309": (f"{VERSION} deliver(colour=R,radius=1.0,x=-1e309,y=0.0)", r"deliver.x: -1e309 is outside", 38),
    "400-digits": (f"{VERSION} fetch(colour=R,reach={'9' * 400})", r"fetch.reach: number longer than 32 characters", 29),
    "1e-400-radius": (f"{VERSION} fetch(colour=R,reach=1e-400)", r"fetch.reach: 1e-400 is outside \[0.001, 100.0\]", 29),
    "inf": (f"{VERSION} fetch(colour=R,reach=inf)", r"fetch.reach: expected a number, found 'inf\)'", 29),
    "nan": (f"{VERSION} fetch(colour=R,reach=nan)", r"fetch.reach: expected a number, found 'nan\)'", 29),
    "hex": (f"{VERSION} deliver(colour=R,radius=1.0,x=0x10,y=0.0)", r"expected '\)', found 'x'", 39),
    "underscore": (f"{VERSION} fetch(colour=R,reach=1_0)", r"expected '\)', found '_'", 30),
    "plus": (f"{VERSION} fetch(colour=R,reach=+1)", r"fetch.reach: expected a number, found '\+1\)'", 29),
    "leading-zero": (f"{VERSION} deliver(colour=R,radius=1.0,x=01,y=0.0)", r"expected '\)', found '1'", 39),
    "colour-number": (f"{VERSION} sense(colour=0)", r"sense.colour: expected a colour R, G, Y or B, found '0'", 21),
    # unknown behaviour names, python code
    "__import__": (f"{VERSION} __import__('os').system('true')", r"expected a behaviour or parameter name, found '_'", 8),
    "os.system": (f"{VERSION} os.system('true')", r"unknown behaviour 'os'", 8),
    "eval": (f"{VERSION} eval(colour=R)", r"unknown behaviour 'eval'", 8),
    "exec-child": (f"{VERSION} seq({R},exec(print))", r"unknown behaviour 'exec'", 28),
    "open": (f"{VERSION} open(colour=R)", r"unknown behaviour 'open'", 8),
    "lambda": (f"{VERSION} lambda(x=1)", r"unknown behaviour 'lambda'", 8),
    "avoid": (f"{VERSION} avoid()", r"unknown behaviour 'avoid'", 8),  # robot-level, not shareable
    "walk": (f"{VERSION} seq({R},walk())", r"unknown behaviour 'walk'", 28),
    "dunder-param": (f"{VERSION} sense(__class__=R)", r"expected a behaviour or parameter name, found '_'", 14),
    "param-code": (f"{VERSION} sense(colour=__import__('os'))", r"sense.colour: expected a colour R, G, Y or B, found '_'", 21),
    "python": ("import os; os.system('true')", r"expected version header 'ephem/1', found 'import'", 0),
    "python-after": (f"{VERSION} {R}; import os", r"unexpected text after the tree", 23),
    "json": ('{"kind": "seq"}', r"expected version header", 0),
    "pickle": (b"\x80\x04\x95\x10\x00", r"not valid UTF-8", 0),
    # structure
    "empty": ("", r"expected version header 'ephem/1', found ''", 0),
    "empty-bytes": (b"", r"expected version header 'ephem/1', found ''", 0),
    "header-only": (VERSION, r"expected ' ' after the version header, found 'end of string'", 7),
    "header-space": (VERSION + " ", r"expected a behaviour or parameter name, found 'end of string'", 8),
    "version-2": ("ephem/2 " + R, r"expected version header 'ephem/1', found 'ephem/2'", 0),
    "version-10": ("ephem/10 " + R, r"expected ' ' after the version header, found '0'", 7),
    "upper": ("EPHEM/1 " + R, r"expected version header", 0),
    "empty-seq": (f"{VERSION} seq()", r"composite 'seq' needs at least one child", 8),
    "seq-param": (f"{VERSION} seq(colour=R)", r"unknown behaviour 'colour'", 12),
    "leaf-child": (f"{VERSION} sense({R})", r"unknown parameter 'sense' for 'sense'", 14),
    "missing": (f"{VERSION} deliver(colour=R,x=1.0,y=1.0)", r"'deliver' is missing parameter 'radius'", 8),
    "twice": (f"{VERSION} sense(colour=R,colour=G)", r"parameter 'colour' given twice", 23),
    "trailing-comma": (f"{VERSION} seq({R},)", r"expected a behaviour or parameter name, found '\)'", 28),
    "space-inside": (f"{VERSION} seq( {R})", r"expected a behaviour or parameter name, found ' '", 12),
    "newline-after": (f"{VERSION} {R}\n", r"unexpected text after the tree", 23),
    "unclosed": (f"{VERSION} seq({R}", r"expected '\)', found end of string", 27),
    # NUL bytes
    "nul-header": (f"ephem/1\x00{R}", r"expected ' ' after the version header, found '\\x00'", 7),
    "nul-inside": (f"{VERSION} sense(colour=R\x00)", r"expected '\)', found '\\x00'", 22),
    "nul-bytes": (b"\x00" * 100, r"expected version header", 0),
    # non-UTF-8 bytes
    "bad-utf8": (b"ephem/1 seq(\xff\xfe)", r"not valid UTF-8", 12),
    "overlong": (b"ephem/1 sense(colour\xc0\xbdR)", r"not valid UTF-8", 20),
    "lone-continuation": (b"ephem/1 \x80", r"not valid UTF-8", 8),
    "surrogate-bytes": (b"ephem/1 \xed\xa0\x80", r"not valid UTF-8", 8),
    "latin1": ("ephem/1 sense(colour=R)\u00e9".encode("latin-1"), r"not valid UTF-8", 23),
    "surrogate-str": ("ephem/1 \ud800", r"expected a behaviour or parameter name, found '\\ud800'", 8),
    # unicode look-alikes
    "cyrillic-s": (f"{VERSION} \u0455eq({R})", r"expected a behaviour or parameter name, found '\u0455'", 8),
    "cyrillic-e-name": (f"{VERSION} s\u0435q({R})", r"unknown behaviour 's'", 8),
    "fullwidth-paren": (f"{VERSION} seq\uff08{R})", r"expected '\(', found '\uff08'", 11),
    "fullwidth-R": (f"{VERSION} sense(colour=\uff32)", r"sense.colour: expected a colour R, G, Y or B, found '\uff32'", 21),
    "arabic-digit": (f"{VERSION} fetch(colour=R,reach=\u0663)", r"fetch.reach: expected a number, found '\u0663\)'", 29),
    "fullwidth-digit": (f"{VERSION} fetch(colour=R,reach=\uff11.0)", r"fetch.reach: expected a number", 29),
    "superscript": (f"{VERSION} fetch(colour=R,reach=1e\u00b2)", r"expected '\)', found 'e'", 30),
    "division-slash": (f"ephem\u22151 {R}", r"expected version header", 0),
    "nbsp": (f"{VERSION}\u00a0{R}", r"expected ' ' after the version header, found '\\xa0'", 7),
    "kelvin": (f"{VERSION} sense(colour=\u212a)", r"sense.colour: expected a colour", 21),
    "combining": (f"{VERSION} se\u0301q({R})", r"unknown behaviour 'se'", 8),
    "lowercase-colour": (f"{VERSION} sense(colour=r)", r"sense.colour: expected a colour R, G, Y or B, found 'r'", 21),
    "zero-width": (f"{VERSION} seq\u200b({R})", r"expected '\(', found '\\u200b'", 11),
    # sizes
    "1MB-str": (VERSION + " " + "a" * (1 << 20), r"string longer than 4096 characters \(1048584\)", MAX_LENGTH),
    "1MB-bytes": (b"\xff" * (1 << 20), r"string longer than 4096 characters", MAX_LENGTH),
    "1MB-valid-repeat": ((VERSION + " " + ",".join([R] * 70000)).encode(), r"string longer than 4096", MAX_LENGTH),
    "4097-multibyte": ("é" * 4097, r"string longer than 4096 characters \(4097\)", MAX_LENGTH),
    # not a string at all
    "none": (None, r"expected a string, got NoneType", 0),
    "int": (12345, r"expected a string, got int", 0),
    "list": ([VERSION, R], r"expected a string, got list", 0),
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_hostile_string(name):
    text, message, position = HOSTILE[name]
    outcome = check(text)
    assert isinstance(outcome, SubtreeParseError), f"{name} was accepted: {outcome}"
    assert re.match(message, outcome.reason), outcome.reason
    assert outcome.position == position, (outcome.reason, outcome.position)


def test_a_valid_string_with_multibyte_neighbours_is_still_valid_as_bytes():
    text = handler_string(0)
    assert parse(text.encode("utf-8")) == parse(text)
    # Within the UTF-8 byte bound, a multibyte string is judged on its characters.
    assert check(("é" * 4096).encode()).reason.startswith("expected version header")


def test_parse_evaluates_and_imports_nothing(monkeypatch):
    """No eval/exec/compile/__import__ happens while parsing, whatever the input."""
    importlib.import_module("ephem_agent.codec")  # everything the parser needs is loaded already
    calls = []

    def spy(name):
        real = getattr(builtins, name)

        def wrapper(*args, **kwargs):
            calls.append((name, args[:1]))
            return real(*args, **kwargs)

        return wrapper

    modules_before = set(sys.modules)
    for name in ("eval", "exec", "compile", "__import__"):
        monkeypatch.setattr(builtins, name, spy(name))
    try:
        for text, _, _ in HOSTILE.values():
            with contextlib.suppress(SubtreeParseError):
                parse(text)
        parse(handler_string(0))
    finally:
        monkeypatch.undo()
    assert calls == []
    assert set(sys.modules) == modules_before


def test_one_megabyte_returns():
    """Big inputs are refused up front (no timing assertion: it just has to come back)."""
    for text in (VERSION + " " + R * 70000, (VERSION + " seq(" + R * 70000).encode(), "ephem/1 " + "(" * (1 << 20)):
        assert len(text) >= 1 << 20
        assert isinstance(check(text), SubtreeParseError)
