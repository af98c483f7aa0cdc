"""The docs are reference for users: today's facts, each with its command (docs/, README.md).

- No document tells the history of the work that made it (numbered sessions or rounds, issue
  numbers, "we tried", "before/after", "was fixed"): git keeps the history.
- No path of a development machine appears (/work/..., /root/..., /home/..., /tmp/... as a
  place for a user's files, ../shared).
- docs/performance.md and docs/robustness.md fit in 300 lines each.
- A section that one document names in another (docs/X.md, "Section") exists there.

Each rule is a plain function over text, and each is first shown to catch a bad sample.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [*sorted((ROOT / "docs").rglob("*.md")), ROOT / "README.md"]
LINE_CAPS = {"docs/performance.md": 300, "docs/robustness.md": 300}

HISTORY = [
    (re.compile(r"\bsessions?\s+\d+", re.I), "a numbered session"),
    (re.compile(r"\b(?:this|that|other|previous|earlier|last|next)\s+sessions?\b", re.I), "a session of the work"),
    (re.compile(r"\bround\s+\d+\b", re.I), "a numbered round"),
    (re.compile(r"\b(?:this|last|previous|earlier|next)\s+round\b", re.I), "a round of the work"),
    (re.compile(r"\bissues?\s*#?\d+\b", re.I), "an issue number"),
    (re.compile(r"\bbefore\s*/\s*after\b", re.I), "before/after"),
    (re.compile(r"\bwe\s+(?:tried|fixed|found|changed|did)\b", re.I), "what we did"),
    (re.compile(r"\b(?:was|were|got)\s+fixed\b", re.I), "what was fixed"),
    (re.compile(r"\bformerly\b", re.I), "what it was formerly"),
    (re.compile(r"\bthis\s+(?:branch|work)\b", re.I), "this branch or work"),
]
# A path of this machine: not after a word character, a dot or a tilde (URLs, ~/x, ./x stay allowed).
MACHINE_PATH = re.compile(r"(?<![\w.~-])/(?:work|root|home|Users|tmp)/[^\s`'\")\]]*|(?<![\w.])\.\./shared\b")
SECTION_REFERENCE = re.compile(r"docs/([\w/]+\.md),\s+\"([^\"]+)\"")
HEADING = re.compile(r"^#+\s+(.+?)\s*$", re.M)


def line_of(text: str, offset: int) -> int:
    return text.count("\n", 0, offset) + 1


def history_words(text: str) -> list[str]:
    """Every phrase of ``text`` that tells the history of the work, as 'line N: phrase (why)'."""
    return [f"line {line_of(text, m.start())}: {m.group(0)!r} ({why})"
            for pattern, why in HISTORY for m in pattern.finditer(text)]


def machine_paths(text: str) -> list[str]:
    """Every path of a development machine in ``text``, as 'line N: path'."""
    return [f"line {line_of(text, m.start())}: {m.group(0)!r}" for m in MACHINE_PATH.finditer(text)]


def lines_over(text: str, cap: int) -> int:
    """How many lines ``text`` has beyond ``cap`` (0 when it fits)."""
    return max(0, len(text.splitlines()) - cap)


def missing_sections(text: str, read_doc) -> list[str]:
    """Each 'docs/X.md, "Section"' of ``text`` whose X has no heading starting with Section."""
    missing = []
    for m in SECTION_REFERENCE.finditer(text):
        doc, name = m.group(1), " ".join(m.group(2).split())
        headings = [" ".join(h.split()) for h in HEADING.findall(read_doc(doc))]
        if not any(h.startswith(name) for h in headings):
            missing.append(f"line {line_of(text, m.start())}: docs/{doc} has no section {name!r}")
    return missing


def rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def read_doc(doc: str) -> str:
    path = ROOT / "docs" / doc
    return path.read_text(encoding="utf-8") if path.is_file() else ""


BAD = """# Performance
## Session 5: where the time goes
This round made it 2x faster (issue 14). Before/after: 9.9x against 4.9x.
We tried a content filter; the stuck start-up was fixed, formerly `sharing: false`.
In this session's last
round 3 we measured, on this branch:
    time scripts/run sweep config/study.yaml --out /work/runs/study
    git worktree add /tmp/inproc_base a7ddd76; ls ../shared/reference /root/x /home/me/ephem
See docs/robustness.md, "No such section".
"""
GOOD = """# Performance
Fixtures are made once per session; the quietest of 3 rounds counts (`--rounds 2`).
Run it with `scripts/run sweep config/study.yaml --out runs/study`, ~/ephem/scripts/env.sh,
./scripts/run, https://example.org/home/page and /dev/shm; measured at 0bde177.
See docs/robustness.md, "Open problems", and docs/performance.md, "Memory per robot
node".
"""


def test_the_checkers_catch_a_bad_sample_and_pass_a_good_one():
    found = " | ".join(history_words(BAD))
    for phrase in ("Session 5", "This round", "issue 14", "Before/after", "We tried", "was fixed", "formerly",
                   "this session", "round 3", "this branch"):
        assert phrase in found, (phrase, found)
    paths = " | ".join(machine_paths(BAD))
    for path in ("/work/runs/study", "/tmp/inproc_base", "../shared", "/root/x", "/home/me/ephem"):
        assert path in paths, (path, paths)
    assert "line 8" in paths
    assert missing_sections(BAD, read_doc) == ["line 9: docs/robustness.md has no section 'No such section'"]
    assert history_words(GOOD) == []
    assert machine_paths(GOOD) == []
    assert missing_sections(GOOD, read_doc) == []


def test_the_line_cap_counts_lines():
    assert lines_over("a\n" * 300, 300) == 0
    assert lines_over("a\n" * 301, 300) == 1


@pytest.mark.parametrize("path", DOCS, ids=rel)
def test_no_document_tells_the_history_of_the_work(path):
    assert history_words(path.read_text(encoding="utf-8")) == [], rel(path)


@pytest.mark.parametrize("path", DOCS, ids=rel)
def test_no_document_holds_a_path_of_a_development_machine(path):
    assert machine_paths(path.read_text(encoding="utf-8")) == [], rel(path)


@pytest.mark.parametrize("name", sorted(LINE_CAPS))
def test_the_reference_docs_fit_their_line_cap(name):
    text = (ROOT / name).read_text(encoding="utf-8")
    assert lines_over(text, LINE_CAPS[name]) == 0, f"{name}: {len(text.splitlines())} lines, cap {LINE_CAPS[name]}"


@pytest.mark.parametrize("path", DOCS, ids=rel)
def test_every_section_a_document_names_exists(path):
    assert missing_sections(path.read_text(encoding="utf-8"), read_doc) == [], rel(path)
