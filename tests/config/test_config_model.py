"""The one config model (issue 12) and its overrides (issue 16): defaults in one place, --set, extends, errors."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import yaml

from ephem_core.config import BrainConfig, TrialSpec, WorldConfig, load_experiment
from ephem_core.config.params import parameters
from ephem_core.config.reference import defaults_yaml, main, markdown
from ephem_core.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "config" / "demo.yaml"
STUDY = ROOT / "config" / "study.yaml"


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


# ------------------------------------------------------------ one source of defaults


def test_parameter_doc_and_defaults_yaml_are_current():
    """docs/parameters.md and config/defaults.yaml are generated from the model; regenerate when this fails."""
    assert (ROOT / "docs" / "parameters.md").read_text(encoding="utf-8") == markdown(), \
        "docs/parameters.md is stale: python -m ephem_core.config.reference --write"
    assert (ROOT / "config" / "defaults.yaml").read_text(encoding="utf-8") == defaults_yaml(), \
        "config/defaults.yaml is stale: python -m ephem_core.config.reference --write"
    assert main(["--check", "--root", str(ROOT)]) == 0


def test_stale_doc_is_detected(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "config").mkdir()
    assert main(["--write", "--root", str(tmp_path)]) == 0
    assert main(["--check", "--root", str(tmp_path)]) == 0
    doc = tmp_path / "docs" / "parameters.md"
    doc.write_text(doc.read_text().replace("0.33", "5.0"))
    assert main(["--check", "--root", str(tmp_path)]) == 1


def test_every_parameter_is_documented_with_unit_range_and_meaning():
    doc = markdown()
    for cls, section in ((WorldConfig, "world"), (BrainConfig, "brain")):
        for info in parameters(cls):
            assert info.spec.meaning
            assert f"{section}.{info.name}" in doc
    for key in ("brain.avoid_distance", "brain.wall_margin", "brain.link_loss", "brain.link_max_delay",
                "trial.robots", "trial.base_seed"):
        assert f"`{key}`" in doc


def test_an_empty_file_gives_the_defaults_yaml_values(tmp_path):
    """No extends, nothing set: the trial equals one that extends config/defaults.yaml (the reference's values)."""
    bare = load_experiment(write(tmp_path / "bare.yaml", "conditions: {c: {}}\n")).spec("c", 0)
    extended = load_experiment(write(tmp_path / "ext.yaml", f"extends: {ROOT / 'config' / 'defaults.yaml'}\n"
                                                            "conditions: {c: {}}\n")).spec("c", 0)
    assert bare.world == extended.world
    assert bare.brain == extended.brain
    assert bare.kinds == extended.kinds
    values = yaml.safe_load((ROOT / "config" / "defaults.yaml").read_text())
    assert (bare.brain.comm_range, bare.world.sensing_range, bare.brain.wait_iterations) == (6.33, 0.7, 501)
    assert values["brain"]["comm_range"] == 6.33
    assert values["world"]["sensing_range"] == 0.7


def test_speed_and_turn_are_one_parameter_each(tmp_path):
    spec = load_experiment(DEMO, ["world.max_speed=0.8", "world.max_turn=2.5"]).spec(None)
    assert (spec.brain.cruise_speed, spec.brain.max_turn) == (0.8, 2.5)
    bad = write(tmp_path / "bad.yaml", "brain: {cruise_speed: 1.0}\n")
    with pytest.raises(ConfigError, match=r"brain\.cruise_speed: unknown parameter \(it follows world\.max_speed"):
        load_experiment(bad)
    with pytest.raises(ConfigError, match="world.max_turn"):
        dataclasses.replace(spec, brain=dataclasses.replace(spec.brain, max_turn=1.0))


# ------------------------------------------------------------ effective config in the bag metadata


def test_spec_dict_is_the_effective_config_and_round_trips(tmp_path):
    config = write(tmp_path / "bare.yaml", "trial: {iterations: 300, robots: {I: 3, M: 1}}\nconditions: {c: {}}\n")
    spec = load_experiment(config).spec("c", 2)
    data = spec.to_dict()
    assert data["world"]["target_counts"] == [25, 25, 25, 25]  # from the model, not from any file
    assert set(data["world"]) == {"arena_width", "arena_height", "zone_size", "zone_margin", "spawn_size", "obstacles",
                                  "dt", "max_speed", "max_turn", "robot_radius", "sensing_range",
                                  "robot_sensing_range", "reach", "target_counts", "state_period", "n_robots"}
    assert data["brain"]["comm_range"] == 6.33
    assert data["brain"]["cruise_speed"] == data["world"]["max_speed"]
    assert (data["seed"], data["kinds"], data["iterations"]) == (3, "IIIM", 300)
    assert TrialSpec.from_dict(data) == spec
    with pytest.raises(ConfigError, match=r"trial metadata: brain\.memory_size: must be >= 1"):
        TrialSpec.from_dict({**data, "brain": {**data["brain"], "memory_size": 0}})


def test_bag_of_default_targets_is_analysed_with_its_targets(tmp_path):
    """Issue 12 bug 2: targets from the code defaults must reach the analysis (not 0 targets)."""
    from ephem_analysis.aggregate import total_targets
    from ephem_analysis.bags import BagWriter, read_info
    from ephem_bringup.engine import run_trial

    config = write(tmp_path / "bare.yaml", "trial: {iterations: 200, robots: {I: 3, M: 1}}\nconditions: {c: {}}\n")
    spec = load_experiment(config).spec("c", 0)
    bag = tmp_path / "bag"
    with BagWriter(bag, spec.to_dict()) as writer:
        run_trial(spec, sinks=[writer])
    stored = read_info(bag)["spec"]
    assert total_targets(stored) == 100
    assert TrialSpec.from_dict(stored) == spec


# ------------------------------------------------------------ --set


def test_set_types_nested_keys_and_precedence():
    base = load_experiment(STUDY)
    e = load_experiment(STUDY, ["brain.comm_range=2", "brain.learning_mode=none", "brain.eviction=lru",
                                "world.target_counts=[1, 2, 3, 4]", "trial.robots.I=7", "trial.iterations=500",
                                "conditions.T1K.brain.memory_duration=300"])
    t1k, m1 = e.spec("T1K"), e.spec("M1")
    assert t1k.brain.comm_range == 2.0
    assert isinstance(t1k.brain.comm_range, float)
    assert (t1k.brain.sharing, t1k.brain.eviction) == (False, "lru")
    assert t1k.world.target_counts == (1, 2, 3, 4)
    assert t1k.kinds.count("I") == 7
    assert t1k.kinds.count("M") == 5
    assert t1k.world.n_robots == 12
    assert t1k.iterations == 500
    assert t1k.brain.memory_duration == 300  # one condition only
    assert m1.brain.memory_duration == base.spec("M1").brain.memory_duration == 20000
    assert m1.brain.memory_size == 1  # the condition's own value stays where --set does not touch it
    assert load_experiment(STUDY, ["brain.memory_size=3"]).spec("M1").brain.memory_size == 3  # --set wins
    assert load_experiment(DEMO, ["world.target_counts=2,2,2,2"]).spec(None).world.target_counts == (2, 2, 2, 2)
    assert load_experiment(DEMO, ["trial.robots={I: 1, M: 2}"]).spec(None).kinds == ("I", "M", "M")
    flags = load_experiment(DEMO, ["brain.ask_when_full=yes", "brain.memory_size=null", "trial.stop_at_delivered=50"])
    spec = flags.spec(None)
    assert (spec.brain.ask_when_full, spec.brain.memory_size, spec.stop_at_delivered) == (True, None, 50.0)
    with pytest.raises(ConfigError, match="--set brain.ask_when_full=maybe: must be true or false"):
        load_experiment(DEMO, ["brain.ask_when_full=maybe"])


@pytest.mark.parametrize(("override", "fragment"), [
    ("brain.memory_duraton=5", "unknown parameter 'brain.memory_duraton'; did you mean 'brain.memory_duration'?"),
    ("brian.comm_range=5", "unknown section 'brian'; did you mean 'brain'?"),
    ("trial.robots.Q=5", "unknown robot kind 'Q'"),
    ("brain.comm_range=far", "--set brain.comm_range=far: must be a number"),
    ("brain.comm_range=nan", "must be a finite number"),
    ("brain.comm_range=-1", "must be > 0"),
    ("brain.memory_size=2.5", "must be an integer"),
    ("brain.learning_mode=qrx", "must be one of none, qra, qru, eu, ebu, got 'qrx'"),
    ("brain.eviction=newest", "must be one of oldest, lru, reject"),
    ("world.dt=1e-12", "must be >= 0.0001"),
    ("world.target_counts=[1, 2]", "4 integers"),
    ("brain.cruise_speed=1", "did you mean"),
    ("comm_range", "expected KEY=VALUE"),
    ("conditions.T9K.brain.memory_size=1", "unknown condition 'T9K'"),
])
def test_bad_set_is_refused_naming_it(override, fragment):
    with pytest.raises(ConfigError) as error:
        load_experiment(STUDY, [override])
    assert fragment in str(error.value)


def test_set_is_validated_with_the_rest_of_the_trial():
    with pytest.raises(ConfigError, match=r"condition T1K: brain\.pick_reach \(0\.75\) must be < world\.reach"):
        load_experiment(STUDY, ["brain.pick_reach=0.75"])


# ------------------------------------------------------------ files, extends, names


def test_extends_is_relative_to_the_file_that_says_it(tmp_path, monkeypatch):
    write(tmp_path / "base" / "common.yaml", "world: {target_counts: [4, 4, 4, 4]}\ntrial: {robots: {I: 2, M: 1}}\n")
    write(tmp_path / "base" / "mine.yaml", "extends: common.yaml\nbrain: {comm_range: 2.5}\n")
    write(tmp_path / "study" / "exp.yaml", "extends: ../base/mine.yaml\nconditions: {a: {}}\n")
    monkeypatch.chdir(tmp_path)  # neither the cwd nor the first file's folder
    spec = load_experiment(Path("study/exp.yaml")).spec("a")
    assert spec.world.target_counts == (4, 4, 4, 4)
    assert spec.brain.comm_range == 2.5
    assert len(spec.kinds) == 3
    link = tmp_path / "elsewhere" / "link.yaml"
    link.parent.mkdir()
    write(tmp_path / "elsewhere" / "common.yaml", "world: {target_counts: [6, 6, 6, 6]}\n")
    link.symlink_to(tmp_path / "base" / "mine.yaml")
    assert load_experiment(link).spec(None).world.target_counts == (6, 6, 6, 6)  # beside the file as named
    write(tmp_path / "base" / "mine.yaml", "extends: nothere.yaml\n")
    with pytest.raises(ConfigError, match=r"mine\.yaml: extends: .*nothere\.yaml: no such config file"):
        load_experiment(tmp_path / "base" / "mine.yaml")


def test_unknown_key_in_a_file_gets_a_did_you_mean_and_names_the_file(tmp_path):
    config = write(tmp_path / "typo.yaml", "brain: {memory_duraton: 5}\n")
    with pytest.raises(ConfigError) as error:
        load_experiment(config)
    assert str(error.value) == f"{config}: brain.memory_duraton: unknown parameter; did you mean 'memory_duration'?"
    in_condition = write(tmp_path / "cond.yaml", "conditions: {A: {wrold: {}}}\n")
    with pytest.raises(ConfigError, match=r"conditions\.A\.wrold: unknown section; did you mean 'world'\?"):
        load_experiment(in_condition)


def test_a_file_without_conditions_says_what_its_default_condition_is(tmp_path):
    config = write(tmp_path / "one.yaml", "brain: {pick_reach: 0.29}\nworld: {reach: 0.2}\n")
    with pytest.raises(ConfigError) as error:
        load_experiment(config)
    assert "condition default (the file has no conditions: section, so its one condition is 'default')" \
        in str(error.value)
    assert load_experiment(write(tmp_path / "two.yaml", "")).condition_names() == ["default"]


def test_exponent_floats_are_numbers_and_extends_errors_name_the_chain(tmp_path):
    """PyYAML (YAML 1.1) reads 1e-3 as a string; the model's loader reads it as the number it is."""
    config = write(tmp_path / "exp.yaml", "world: {dt: 5e-3}\nbrain: {comm_range: 2E+0}\n")
    spec = load_experiment(config).spec(None)
    assert (spec.world.dt, spec.brain.comm_range) == (0.005, 2.0)
    write(tmp_path / "parent.yaml", "brain: {comm_rnage: 1}\n")
    child = write(tmp_path / "child.yaml", "extends: parent.yaml\n")
    with pytest.raises(ConfigError) as error:
        load_experiment(child)
    assert str(error.value) == (f"{child}: extends: {tmp_path / 'parent.yaml'}: brain.comm_rnage: unknown parameter; "
                                "did you mean 'comm_range'?")



def test_the_earlier_model_file_holds_the_named_options():
    """config/earlier_model.yaml is EARLIER_WORLD and OPEN_WINDOW_MODEL: one fact, two places, checked."""
    from ephem_core.config.brain import OPEN_WINDOW_MODEL
    from ephem_core.config.world import EARLIER_WORLD

    values = yaml.safe_load((ROOT / "config" / "earlier_model.yaml").read_text())
    assert values["world"] == EARLIER_WORLD
    assert values["brain"] == OPEN_WINDOW_MODEL
    spec = load_experiment(ROOT / "config" / "earlier_model.yaml").spec(None)
    assert (spec.brain.answers, spec.brain.wait_iterations, spec.brain.forgetting) == ("any_knower", 0, "subtree_age")
    assert (spec.world.arena_width, spec.world.dt, spec.brain.dt) == (20.0, 0.01, 0.01)
