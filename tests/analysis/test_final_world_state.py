"""The world publishes its state at the end of a trial, so viewer, movie and report end on the same figures."""

from __future__ import annotations

from analysis_helpers import DEMO, Capture

from ephem_bringup.engine import run_trial
from ephem_core.config import load_experiment
STATE = "/world/state"  # as recorded


def _states(spec):
    capture = Capture()
    rows = run_trial(spec, sinks=[capture])
    return rows, [m for topic, _, m in capture.messages if topic == STATE]


def test_the_last_step_has_a_state_whatever_the_period():
    spec = load_experiment(DEMO).spec("demo", 0, 250)
    rows, states = _states(spec)
    assert [s.step for s in states] == [0, 100, 200, 249]
    assert sum(states[-1].delivered) == rows[-1]["delivered"]  # the last frame says what the report says
    on_period = load_experiment(DEMO).spec("demo", 0, 201)
    assert [s.step for s in _states(on_period)[1]] == [0, 100, 200]  # 200 is both the period's and the last


def test_a_trial_stopped_early_ends_on_its_state_too():
    experiment = load_experiment(DEMO, ["trial.stop_at_delivered=5", "world.state_period=150"])
    spec = experiment.spec("demo", 0, 2000)
    rows, states = _states(spec)
    stopped = int(rows[-1]["iteration"])
    assert stopped < 2000
    assert states[-1].step == stopped - 1
    assert sum(states[-1].delivered) == rows[-1]["delivered"]


def _bag_states(bag):
    from ephem_analysis.bags import iter_messages

    return [message for _, _, message in iter_messages(bag, {STATE})]


def test_the_ros_world_publishes_the_same_final_state(ros_domain, tmp_path):
    from ephem_analysis.bags import BagWriter

    from ephem_bringup.swarm import run_trial_ros

    bag = tmp_path / "ros"
    run_trial_ros(str(DEMO), "demo", 0, str(bag), ros_domain.domain_id, 250, log_dir=str(tmp_path / "logs"),
                  quiet=True)
    spec = load_experiment(DEMO).spec("demo", 0, 250)
    with BagWriter(tmp_path / "inproc", spec.to_dict()) as writer:
        run_trial(spec, sinks=[writer])
    from_ros, inproc = _bag_states(bag), _bag_states(tmp_path / "inproc")
    assert [s.step for s in from_ros] == [0, 100, 200, 249]
    assert from_ros == inproc
