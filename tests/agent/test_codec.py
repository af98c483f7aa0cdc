"""The subtree codec: property tests over generated trees, plus the documented examples and limits."""

from __future__ import annotations

import hashlib
import math
import re
from pathlib import Path

import pytest
from hypothesis import HealthCheck, assume, event, example, given, settings
from hypothesis import strategies as st

from agent_helpers import handler_string
from ephem_agent import codec
from ephem_agent.codec import MAX_DEPTH, MAX_LENGTH, MAX_NODES, MAX_NUMBER_LENGTH, VERSION, parse, serialize
from ephem_core.errors import SubtreeParseError
from ephem_core.messages import BLUE, COLOURS, GREEN, RED, YELLOW
from ephem_agent.subtree import COMPOSITES, SCHEMA, Node, colour_handler, composite, handled_colour, leaf, subtree_hash

# ------------------------------------------------------------------ strategies


def value_strategy(spec) -> st.SearchStrategy:
    if spec == "colour":
        return st.sampled_from(COLOURS)
    _, low, high = spec
    specials = [v for v in (low, high, 1e-3, -0.0, 0.0, 1.0, 0.1, 1e-300, 5e-324, 9999.999999999998,
                            math.nextafter(high, low), math.nextafter(low, high), 1 / 3)
                if low <= v <= high]
    return st.sampled_from(specials) | st.floats(low, high, allow_nan=False, allow_infinity=False)


def leaf_strategy(kind: str) -> st.SearchStrategy:
    schema = SCHEMA[kind]
    return st.fixed_dictionaries({key: value_strategy(spec) for key, spec in schema.items()}).map(
        lambda params: leaf(kind, **params)
    )


LEAVES = st.one_of([leaf_strategy(kind) for kind in SCHEMA])


@st.composite
def trees(draw, depth: int = 1, budget: int = MAX_NODES) -> Node:
    """A random tree of whitelisted nodes, at most ``budget`` nodes and MAX_DEPTH levels.

    Returns the tree; ``count_nodes`` gives its size. Composites get 1..3 children.
    """
    if depth >= MAX_DEPTH or budget < 2 or draw(st.integers(0, 2)) == 0:
        return draw(LEAVES)
    kind = draw(st.sampled_from(COMPOSITES))
    n = draw(st.integers(1, min(3, budget - 1)))
    remaining = budget - 1
    children = []
    for i in range(n):
        child = draw(trees(depth + 1, remaining - (n - 1 - i)))
        remaining -= count_nodes(child)
        children.append(child)
    return composite(kind, *children)


def count_nodes(node: Node) -> int:
    return sum(1 for _ in node.walk())


def depth_of(node: Node) -> int:
    return 1 + max((depth_of(c) for c in node.children), default=0)


def fits(node: Node) -> bool:
    return len(serialize(node)) <= MAX_LENGTH


def equal_variant(node: Node) -> Node:
    """A tree that compares equal to ``node`` but is built from other Python numbers.

    Zeros change sign and integral floats become ints: both are the same value.
    """
    params = []
    for key, value in node.params:
        if isinstance(value, float):
            if value == 0.0:
                value = -value
            elif value.is_integer():
                value = int(value)
        params.append((key, value))
    return Node(node.kind, tuple(params), tuple(equal_variant(c) for c in node.children))


PROPERTY = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


# ------------------------------------------------------------------ properties


@PROPERTY
@given(trees())
@example(colour_handler(RED, 1.0, 1.0, 0.75, 0.3))
@example(leaf("deliver", colour=BLUE, radius=1e-3, x=-0.0, y=1e4))
@example(leaf("deliver", colour=GREEN, radius=1e3, x=-1e4, y=5e-324))
def test_round_trip_canonical_form_and_hash(tree):
    """One generated tree, every codec property (one test, so generation is paid once)."""
    assert count_nodes(tree) <= MAX_NODES
    assert depth_of(tree) <= MAX_DEPTH
    event(f"nodes {min(count_nodes(tree), 40) // 10 * 10}+")
    event(f"depth {depth_of(tree)}")
    assume(fits(tree))
    text = serialize(tree)

    # parse(serialize(t)) == t, with exact floats (the only liberty is the sign of zero).
    back = parse(text)
    assert back == tree
    for mine, theirs in zip(tree.walk(), back.walk(), strict=True):
        for (k1, v1), (k2, v2) in zip(mine.params, theirs.params, strict=True):
            assert k1 == k2
            assert type(v2) is (int if SCHEMA[mine.kind][k1] == "colour" else float)
            assert v1 == v2
            assert (v1 + 0.0).hex() == (v2 + 0.0).hex()

    # serialize is stable and deterministic.
    assert serialize(back) == text
    assert serialize(parse(serialize(back))) == text
    assert serialize(tree) == text

    # Equal trees give equal strings, whatever Python numbers they were built from.
    other = equal_variant(tree)
    assert other == tree
    assert serialize(other) == text

    # The hash is stable: 16 hex digits of sha256 of the canonical string.
    digest = subtree_hash(text)
    assert re.fullmatch(r"[0-9a-f]{16}", digest)
    assert digest == hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]
    assert subtree_hash(serialize(back)) == digest == subtree_hash(serialize(other))

    # The canonical form is compact: no spaces, shortest round-trip numbers.
    assert text.startswith(VERSION + " ")
    body = text[len(VERSION) + 1 :]
    assert re.fullmatch(r"[a-z_(),=RGYB0-9.e+-]+", body)
    for number in re.findall(r"=([-0-9][^,)]*)", body):
        assert len(number) <= MAX_NUMBER_LENGTH
        assert repr(float(number)) == number


@settings(max_examples=60, deadline=None)
@given(trees(), st.randoms(use_true_random=False))
def test_parameter_order_and_literal_spelling_do_not_matter(tree, rnd):
    """Non-canonical spellings parse to the same tree and re-serialise canonically."""
    assume(fits(tree))

    def spell(node: Node) -> str:
        if node.kind in COMPOSITES:
            return f"{node.kind}({','.join(spell(c) for c in node.children)})"
        items = []
        for key, value in node.params:
            if SCHEMA[node.kind][key] == "colour":
                items.append(f"{key}={'RGYB'[value]}")
            else:
                literal = repr(float(value))
                if "e" not in literal and "." in literal and len(literal) < MAX_NUMBER_LENGTH - 3:
                    literal += "0" * rnd.randint(0, 3)  # trailing zeros
                items.append(f"{key}={literal}")
        rnd.shuffle(items)
        return f"{node.kind}({','.join(items)})"

    text = f"{VERSION} {spell(tree)}"
    assume(len(text) <= MAX_LENGTH)
    assert parse(text) == tree
    assert serialize(parse(text)) == serialize(tree)


# ------------------------------------------------------------------ fixed examples


def test_golden_strings_and_hashes():
    """The canonical string of the innate subtrees, as in docs/stringbt.md (20 x 20 m arena)."""
    assert handler_string(RED) == (
        "ephem/1 seq(sense(colour=R),sel(deliver(colour=R,radius=0.75,x=1.0,y=1.0),fetch(colour=R,reach=0.3)))"
    )
    assert handler_string(YELLOW) == (
        "ephem/1 seq(sense(colour=Y),sel(deliver(colour=Y,radius=0.75,x=19.0,y=19.0),fetch(colour=Y,reach=0.3)))"
    )
    # sha256 of the canonical string, first 16 hex digits: the same on every machine and run.
    assert subtree_hash(handler_string(RED)) == hashlib.sha256(handler_string(RED).encode()).hexdigest()[:16]
    assert len({subtree_hash(handler_string(c)) for c in COLOURS}) == 4


def test_handled_colour_of_each_innate_subtree():
    for colour in COLOURS:
        assert handled_colour(parse(handler_string(colour))) == colour


@pytest.mark.parametrize(
    "text",
    [
        "ephem/1 sense(colour=G)",
        "ephem/1 fetch(reach=100.0,colour=B)",
        "ephem/1 sel(seq(sense(colour=R)),fetch(colour=R,reach=0.001))",
        "ephem/1 deliver(colour=Y,radius=1e-3,x=-10000,y=1e4)",
        "ephem/1 deliver(y=0,x=-0,radius=1000.000,colour=R)",
    ],
)
def test_accepts_valid_strings(text):
    node = parse(text)
    assert parse(serialize(node)) == node
    assert parse(text.encode("utf-8")) == node  # bytes are accepted as UTF-8


def test_signed_zero_prints_as_zero():
    assert serialize(leaf("deliver", colour=RED, radius=1.0, x=-0.0, y=0.0)) == (
        "ephem/1 deliver(colour=R,radius=1.0,x=0.0,y=0.0)"
    )


def test_exact_limits():
    sense = "sense(colour=R)"
    # MAX_DEPTH levels are fine, one more is not.
    deep = VERSION + " " + "seq(" * (MAX_DEPTH - 1) + sense + ")" * (MAX_DEPTH - 1)
    assert depth_of(parse(deep)) == MAX_DEPTH
    too_deep = VERSION + " " + "seq(" * MAX_DEPTH + sense + ")" * MAX_DEPTH
    with pytest.raises(SubtreeParseError, match=rf"tree deeper than {MAX_DEPTH} levels") as error:
        parse(too_deep)
    assert error.value.position == len(VERSION) + 1 + 4 * MAX_DEPTH
    # MAX_NODES behaviours are fine, one more is not.
    wide = f"{VERSION} seq({','.join([sense] * (MAX_NODES - 1))})"
    assert count_nodes(parse(wide)) == MAX_NODES
    too_wide = f"{VERSION} seq({','.join([sense] * MAX_NODES)})"
    with pytest.raises(SubtreeParseError, match=rf"more than {MAX_NODES} behaviours"):
        parse(too_wide)


def padded_string(length: int) -> str:
    """A valid string of exactly ``length`` characters: zeros padded into number literals."""
    delivers = ["deliver(colour=R,radius=1.0,x=1.0,y=1.0)"] * (MAX_NODES - 2)
    text = f"{VERSION} seq(sense(colour=R),{','.join(delivers)})"
    literals = [list(lit) for lit in re.findall(r"1\.0", text)]
    parts = re.split(r"1\.0", text)
    missing = length - len(text)
    i = 0
    while missing > 0:
        if len(literals[i]) < MAX_NUMBER_LENGTH:
            literals[i].append("0")
            missing -= 1
        i = (i + 1) % len(literals)
    out = parts[0] + "".join("".join(lit) + part for lit, part in zip(literals, parts[1:], strict=True))
    assert len(out) == length
    return out


def test_length_limit():
    assert handled_colour(parse(padded_string(MAX_LENGTH))) == RED
    with pytest.raises(SubtreeParseError, match=rf"string longer than {MAX_LENGTH} characters \({MAX_LENGTH + 1}\)"):
        parse(padded_string(MAX_LENGTH + 1))


def test_number_length_limit():
    ok = "ephem/1 fetch(colour=R,reach=1." + "0" * (MAX_NUMBER_LENGTH - 2) + ")"
    assert parse(ok).param("reach") == 1.0
    with pytest.raises(SubtreeParseError, match=rf"number longer than {MAX_NUMBER_LENGTH} characters"):
        parse(ok.replace("1.", "1.0", 1))


@pytest.mark.parametrize("kind", sorted(SCHEMA))
def test_every_range_is_enforced_at_its_bounds(kind):
    base = {key: ("R" if spec == "colour" else repr(float(spec[1]))) for key, spec in SCHEMA[kind].items()}
    for key, spec in SCHEMA[kind].items():
        if spec == "colour":
            continue
        _, low, high = spec
        for value, ok in ((low, True), (high, True), (math.nextafter(low, -math.inf), False),
                          (math.nextafter(high, math.inf), False)):
            params = dict(base, **{key: repr(value)})
            text = f"{VERSION} {kind}({','.join(f'{k}={v}' for k, v in params.items())})"
            if ok:
                assert parse(text).param(key) == value
            else:
                with pytest.raises(SubtreeParseError, match=rf"^{kind}\.{key}: .* is outside \["):
                    parse(text)


def test_a_tree_too_long_in_canonical_form_is_rejected():
    """Short literals grow when canonical (1e4 -> 10000.0); such a tree must not be accepted.

    Otherwise the robot that grafts it would hold a string no other robot can parse.
    """
    d = "deliver(colour=R,radius=1e3,x=1e4,y=-1.2345678901234567e-300)"
    text = f"{VERSION} seq(sense(colour=R),{','.join([d] * 62)})"
    assert len(text) <= MAX_LENGTH
    with pytest.raises(SubtreeParseError, match=rf"canonical form longer than {MAX_LENGTH} characters") as error:
        parse(text)
    assert error.value.position == len(VERSION) + 1
    # With one deliver fewer it fits, and then it round-trips.
    shorter = f"{VERSION} seq(sense(colour=R),{','.join([d] * 55)})"
    node = parse(shorter)
    assert len(serialize(node)) <= MAX_LENGTH
    assert parse(serialize(node)) == node


def test_codec_constants_are_documented_values():
    assert (codec.VERSION, MAX_LENGTH, MAX_DEPTH, MAX_NODES, MAX_NUMBER_LENGTH) == ("ephem/1", 4096, 8, 64, 32)


# ------------------------------------------------------------------ docs/stringbt.md stays true

DOC = Path(__file__).resolve().parents[2] / "docs" / "stringbt.md"


def doc_table(heading: str, first_plain: bool = False) -> list[tuple[str, ...]]:
    """Rows of the first table after ``heading`` whose cells are all in backticks (others skipped).

    With ``first_plain`` the first cell need not be in backticks.
    """
    text = DOC.read_text(encoding="utf-8")
    section = text.split(heading, 1)[1]
    rows, started = [], False
    for line in section.splitlines():
        if line.startswith("|"):
            started = True
            cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
            quoted = cells[1:] if first_plain else cells
            if len(cells) >= 2 and all(len(c) >= 2 and c[0] == c[-1] == "`" for c in quoted):
                rows.append(tuple(c.strip("`") for c in cells))
        elif started:
            break
    return rows


def test_doc_valid_examples_per_colour():
    from ephem_agent.brain import Brain
    from ephem_core.config import BrainConfig, WorldConfig

    rows = doc_table("## Valid examples: one per colour", first_plain=True)
    assert [r[0] for r in rows] == ["R", "G", "Y", "B"]
    brain = Brain("robot_doc", "M", BrainConfig(), WorldConfig().arena, 0, BrainConfig().pick_reach)
    try:
        for letter, text, digest in rows:
            colour = "RGYB".index(letter)
            assert serialize(parse(text)) == text
            assert handled_colour(parse(text)) == colour
            assert subtree_hash(text) == digest
            assert brain.strings[colour] == text  # the defaults still give these strings
    finally:
        brain.close()


def test_doc_canonical_forms():
    rows = doc_table("Other valid strings, with their canonical form:")
    assert len(rows) >= 3
    for text, canonical in rows:
        assert serialize(parse(text)) == canonical


def test_doc_rejected_examples_give_the_documented_messages():
    rows = doc_table("## Rejected examples")
    assert len(rows) >= 30
    for text, message in rows:
        with pytest.raises(SubtreeParseError) as error:
            parse(text)
        assert str(error.value) == message, text


def test_doc_brain_level_rejections():
    rows = doc_table("Rejected by the brain after a successful parse")
    assert len(rows) == 3
    for text, message in rows:
        with pytest.raises(SubtreeParseError) as error:
            handled_colour(parse(text))
        assert str(error.value) == message
