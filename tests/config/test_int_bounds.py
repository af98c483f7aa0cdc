"""Every integer a config or the command line accepts fits what the world and the messages hold (issue 27, 8)."""

from __future__ import annotations

from pathlib import Path

import pytest

from ephem_core.config import load_experiment
from ephem_core.config.params import INT_LIMIT
from ephem_core.config.trial import MAX_SEED
from ephem_core.errors import ConfigError


ROOT = Path(__file__).resolve().parents[2]


def experiment(tmp_path, section: str, body: str):
    path = tmp_path / "big.yaml"
    path.write_text(f"extends: {ROOT / 'config' / 'defaults.yaml'}\n{section}: {{{body}}}\nconditions:\n  a: {{}}\n")
    return load_experiment(path)


@pytest.mark.parametrize(("section", "key"), [("world", "state_period"), ("brain", "memory_size"),
                                              ("brain", "check_period"), ("brain", "query_timeout"),
                                              ("brain", "memory_duration")])
def test_an_integer_beyond_what_the_messages_carry_is_refused(tmp_path, section, key):
    with pytest.raises(ConfigError, match=rf"{section}\.{key}: must be <= {INT_LIMIT} \(the largest integer"):
        experiment(tmp_path, section, f"{key}: {10**20}").spec("a", 0)


def test_the_largest_integer_is_accepted(tmp_path):
    spec = experiment(tmp_path, "brain", f"memory_duration: {INT_LIMIT}").spec("a", 0)
    assert spec.brain.memory_duration == INT_LIMIT


def test_a_trial_whose_seed_does_not_fit_in_64_bits_is_refused():
    experiment_ = load_experiment(ROOT / "config" / "demo.yaml")
    base = experiment_.condition("demo").trial.base_seed
    assert experiment_.spec("demo", MAX_SEED - base).seed == MAX_SEED
    with pytest.raises(ConfigError, match=r"--trial: must be <= .* \(seed = base_seed \+ trial must fit in 64 bits\)"):
        experiment_.spec("demo", 10**30)
