"""The argparse parser an entry point's ``main`` builds, caught as it parses ``--help`` (for the help and
launch-file tests)."""

from __future__ import annotations

import argparse
import importlib

import pytest


def parser_of(module: str, monkeypatch: pytest.MonkeyPatch) -> argparse.ArgumentParser:
    """The parser ``module.main(["--help"])`` builds; its help is on stdout, and it exits 0."""
    caught: list[argparse.ArgumentParser] = []
    original = argparse.ArgumentParser.parse_args

    def spy(self, *args, **kwargs):
        caught.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", spy)
    try:
        with pytest.raises(SystemExit) as exit_info:
            importlib.import_module(module).main(["--help"])
    finally:
        monkeypatch.undo()
    assert exit_info.value.code == 0
    return caught[0]
