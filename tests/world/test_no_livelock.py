"""No livelock (issue 13): on dense runs no carrier holds a target longer than a bound.

The bound is three times the time to drive the arena's diagonal at cruise
speed. No pick-up point is farther than the diagonal from its zone, so a
carrier that only drove would need at most one diagonal time (plus about a
second to turn); Avoid may take at most half of any stretch
(``avoid_patience``), and sidesteps wander: three diagonal times leave room
for that and nothing else. The old Avoid (straight away from the nearest
robot, whatever its bearing) broke it on these runs (a carrier held its
target from step 12 to the end of a 3000-step run: 7 diagonal times).

The runs are small and fast (robots at 2 m/s in a 6 m arena, 2000-3000
steps), but crowded: 20 robots on 36 m^2 is 4.4 times the study's density,
and the corridor keeps every robot within 1.6 m of a wall.
"""

from __future__ import annotations

import math

import pytest

from ephem_bringup.engine import run_trial
from ephem_core import topics
from ephem_core.config import load_experiment
from ephem_core.messages import DELIVERY, DROP, PICKUP

from test_engine import ROOT

DENSE = """\
extends: {defaults}  # ephem's earlier model: this is a test of its sidestep
world: {{arena_width: 6.0, arena_height: 6.0, zone_size: 2.0, target_counts: [30, 30, 30, 30], max_speed: 2.0}}
brain: {{comm_range: 1.0}}  # the brain drives at world.max_speed
trial: {{iterations: 2500, robots: {{I: 0, M: 20}}, trials: 1}}
conditions:
  crowd: {{}}
  learners: {{trial: {{robots: {{I: 10, M: 4, R: 2, G: 2, Y: 1, B: 1}}}}}}
  corridor:
    world: {{arena_width: 10.0, arena_height: 3.2, zone_size: 1.6, target_counts: [20, 20, 20, 20]}}
    trial: {{robots: {{M: 16}}}}
"""


class CarryClock:
    """The longest a robot has held one target, from the world's events."""

    def __init__(self) -> None:
        self.since: dict[int, int] = {}
        self.longest = 0
        self.now = 0

    def write(self, topic: str, step: int, message) -> None:
        if topic == topics.recorded(topics.EVENTS):
            if message.kind == PICKUP:
                self.since[message.robot] = message.step
            elif message.kind in (DELIVERY, DROP):
                self.longest = max(self.longest, message.step - self.since.pop(message.robot))
        elif topic == topics.recorded(topics.CLOCK):
            self.now = step

    def worst(self) -> int:
        """Including targets still held at the end."""
        return max([self.longest, *(self.now - start for start in self.since.values())])


@pytest.fixture(scope="module")
def dense(tmp_path_factory):
    path = tmp_path_factory.mktemp("dense") / "dense.yaml"
    path.write_text(DENSE.format(defaults=ROOT / "config" / "earlier_model.yaml"))
    return load_experiment(path)


@pytest.mark.parametrize(("condition", "trial"), [("crowd", 0), ("crowd", 1), ("crowd", 2), ("learners", 0),
                                              ("corridor", 0)])
def test_no_carrier_holds_a_target_longer_than_three_diagonal_times(dense, condition, trial):
    spec = dense.spec(condition, trial)
    clock = CarryClock()
    rows = run_trial(spec, sinks=[clock])
    diagonal = math.hypot(spec.world.arena_width, spec.world.arena_height) / spec.brain.cruise_speed / spec.world.dt
    assert spec.iterations > 3 * diagonal  # the bound can be broken within the run
    assert rows[-1]["delivered"] > 0
    assert clock.worst() <= 3 * diagonal, (
        f"{condition} trial {trial}: a carrier held its target {clock.worst()} steps "
        f"({clock.worst() / diagonal:.1f} diagonal times)")
