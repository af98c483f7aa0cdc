"""Long runs: targets conserved, one carrier per target, deliveries once, determinism."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ephem_core.messages import (
    ACTION_DROP,
    ACTION_NONE,
    ACTION_PICK,
    DELIVERY,
    DROP,
    NO_TARGET,
    PICKUP,
    Command,
)
from ephem_core.config.world import EARLIER_WORLD, WorldConfig
from ephem_core.seeding import trial_seeds
from ephem_world.world import CARRIED, DELIVERED, FREE, World


def earlier_world(**changes):
    """The world these tests were written for (EARLIER_WORLD: a 20 m arena, corner zones), with changes."""
    return WorldConfig(**{**EARLIER_WORLD, **changes})

SMALL = {
    "arena_width": 8.0,
    "arena_height": 8.0,
    "zone_size": 1.5,
    "max_speed": 3.0,
    "n_robots": 12,
    "target_counts": (6, 6, 6, 6),
    # Pinned, not the calibrated default (0.5 m): the greedy forager needs to
    # see targets from afar for the run to exercise every rule it checks.
    "sensing_range": 3.0,
}


class Ledger:
    """Checks the world's invariants after every step, from its arrays and its events."""

    def __init__(self, w: World):
        self.w = w
        self.delivered_ids: set[int] = set()
        self.kinds: dict[int, int] = {}

    def check(self, events):
        w, c = self.w, self.w.config
        for e in events:
            self.kinds[e.kind] = self.kinds.get(e.kind, 0) + 1
            if e.kind in (PICKUP, DROP, DELIVERY):
                assert e.target not in self.delivered_ids, "a delivered target came back"
            if e.kind == DELIVERY:
                self.delivered_ids.add(e.target)
        status, carrying, carrier = w.target_status, w.carrying, w.target_carrier
        assert set(np.unique(status).tolist()) <= {FREE, CARRIED, DELIVERED}
        # conservation: free + carried + delivered == initial, and the counts agree
        n_free, n_car, n_del = (int(np.sum(status == k)) for k in (FREE, CARRIED, DELIVERED))
        assert n_free + n_car + n_del == c.n_targets == w.n_targets
        assert n_del == w.n_delivered == len(self.delivered_ids) == self.kinds.get(DELIVERY, 0)
        assert w.delivered_counts() == np.bincount(
            w.target_colour[status == DELIVERED], minlength=4
        ).tolist()
        # no two robots carry the same target; carrier and carrying agree both ways
        held = carrying[carrying >= 0]
        assert held.size == np.unique(held).size == n_car
        robots = np.flatnonzero(carrying >= 0)
        assert np.all(carrier[held] == robots)
        assert np.all(status[held] == CARRIED)
        assert np.all(carrier[status != CARRIED] == -1)
        assert np.array_equal(w.target_x[held], w.robot_x[robots])
        assert np.array_equal(w.target_y[held], w.robot_y[robots])
        # everything inside the arena, robots within the wall margin
        r = c.robot_radius
        assert np.all((w.robot_x >= r) & (w.robot_x <= c.arena_width - r))
        assert np.all((w.robot_y >= r) & (w.robot_y <= c.arena_height - r))
        assert np.all((w.target_x >= 0) & (w.target_x <= c.arena_width))
        assert np.all((w.target_y >= 0) & (w.target_y <= c.arena_height))
        assert np.all((w.robot_theta >= -math.pi) & (w.robot_theta < math.pi))


def forager(w: World, obs, rng: np.random.Generator, step: int) -> list[Command]:
    """A crude greedy controller: to the nearest target, then to its zone; some noise."""
    c = w.config
    cmds = []
    for o in obs:
        if o.carrying != NO_TARGET:
            if c.in_zone(o.carrying_colour, o.x, o.y) or rng.random() < 0.003:
                cmds.append(Command(step, action=ACTION_DROP))
                continue
            gx, gy = c.zone_centre(o.carrying_colour)
        elif o.target_ids:
            gx, gy = o.target_xy[0], o.target_xy[1]
            if math.hypot(gx - o.x, gy - o.y) <= c.reach:
                tid = o.target_ids[0] if rng.random() < 0.9 else int(rng.integers(-2, 30))
                cmds.append(Command(step, action=ACTION_PICK, target_id=tid))
                continue
        else:
            cmds.append(Command(step, float(rng.uniform(0, 4)), float(rng.uniform(-5, 5))))
            continue
        err = (math.atan2(gy - o.y, gx - o.x) - o.theta + math.pi) % (2 * math.pi) - math.pi
        cmds.append(Command(step, c.max_speed, 10.0 * err))
    return cmds


def run(trial_seed: int, steps: int, record_obs: bool = False):
    cfg = earlier_world(**SMALL)
    world_rng, robot_seeds = trial_seeds(trial_seed, cfg.n_robots)
    w = World(cfg, world_rng)
    rng = np.random.default_rng(robot_seeds[0])
    ledger = Ledger(w)
    events, observations = [], []
    for step in range(steps):
        obs = w.observations(step, 0)
        if record_obs:
            observations.append(obs)
        ev = w.apply(step, forager(w, obs, rng, step))
        ledger.check(ev)
        events += ev
    return w, ledger, events, observations


def test_long_run_conserves_targets_and_delivers_each_once():
    w, ledger, events, _ = run(11, 2500)
    # the run exercised every rule it checks
    assert ledger.kinds.get(PICKUP, 0) > 20
    assert ledger.kinds.get(DROP, 0) > 0
    assert w.n_delivered >= 10
    delivered = [e.target for e in events if e.kind == DELIVERY]
    assert len(delivered) == len(set(delivered))
    final = w.state(2500)
    assert final.target_status.count(DELIVERED) == sum(final.delivered) == w.n_delivered


def test_same_seed_same_events_and_observations_different_seed_differs():
    _, _, ev_a, obs_a = run(5, 400, record_obs=True)
    _, _, ev_b, obs_b = run(5, 400, record_obs=True)
    assert ev_a == ev_b
    assert obs_a == obs_b
    assert any(e.kind == PICKUP for e in ev_a)
    _, _, ev_c, obs_c = run(6, 400, record_obs=True)
    assert obs_c[0] != obs_a[0]
    assert ev_c != ev_a


def test_initial_state_is_a_function_of_the_rng_only():
    cfg = earlier_world()
    a = World(cfg, np.random.default_rng(1)).state(0)
    b = World(cfg, np.random.default_rng(1)).state(0)
    c = World(cfg, np.random.default_rng(2)).state(0)
    assert a == b
    assert a != c


TINY = earlier_world(
    arena_width=3.0,
    arena_height=3.0,
    zone_size=0.6,
    reach=1.0,
    max_speed=5.0,
    n_robots=6,
    target_counts=(3, 3, 3, 3),
)
command = st.one_of(
    st.none(),
    st.builds(
        lambda v, w, a, t: (v, w, a, t),
        st.floats(-10, 10),
        st.floats(-10, 10),
        st.sampled_from([ACTION_NONE, ACTION_PICK, ACTION_DROP, 7]),
        st.integers(-2, 13),
    ),
)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32), st.lists(st.lists(command, min_size=6, max_size=6), max_size=40))
def test_invariants_hold_for_any_commands(seed, script):
    w = World(TINY, np.random.default_rng(seed))
    ledger = Ledger(w)
    for step, row in enumerate(script):
        cmds = [None if r is None else Command(step, r[0], r[1], r[2], r[3]) for r in row]
        ledger.check(w.apply(step, cmds))
        w.observations(step + 1, 0)
