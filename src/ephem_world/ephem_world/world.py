"""The arena, vectorised: targets, robots, sensing, pick/drop, deliveries.

:class:`World` holds its whole state in numpy arrays (one entry per robot or
per target) and steps it with array operations; the only per-robot Python is
building the :class:`~ephem_core.messages.Observation` objects and reading
the :class:`~ephem_core.messages.Command` objects. No rclpy here: the world
node and the in-process engine both drive this class.

State
-----
Robots ``i = 0 .. n-1``: ``robot_x``, ``robot_y`` [m], ``robot_theta`` [rad,
in ``[-pi, pi)``], ``carrying`` (target id or -1).
Targets ``t = 0 .. T-1``: ``target_x``, ``target_y`` [m], ``target_colour``,
``target_status`` (``FREE`` 0, ``CARRIED`` 1, ``DELIVERED`` 2),
``target_carrier`` (robot index or -1). Target ids are assigned by colour:
the first ``target_counts[RED]`` ids are red, then green, yellow, blue.

Initial placement (from the ``rng`` passed in, in this order)
-------------------------------------------------------------
1. target positions, 2. robot positions, 3. robot headings.
Positions are uniform over the spawn square (``WorldConfig.spawn_bounds``:
the central ``spawn_size`` square, or ``[r, W - r] x [r, H - r]`` with ``r``
the robot radius) outside every zone, by batched rejection sampling: each round draws
``k`` x-coordinates, then ``k`` y-coordinates (``k`` = points still missing)
and keeps, in draw order, those outside all zones. Headings are uniform in
``[-pi, pi)``. Robots may start overlapping one another; pairs already in
contact at the start are not reported as collisions.

One step: :meth:`World.apply`
-----------------------------
Commands are read for all robots; ``None`` means the robot is missing this
step (idle: zero velocity, no action). A non-finite velocity is taken as 0.
The ``step`` field of a command is not checked here (matching commands to
steps is the caller's job). The phases, in order:

0. presence: ``ROBOT_MISSING`` when a robot's command turns ``None``,
   ``ROBOT_REJOINED`` when it comes back (transitions only, not every step).
1. drops: a carrying robot whose action is ``ACTION_DROP`` lets go of its
   target (whatever ``target_id`` says). If the robot's centre is in the zone
   of the target's colour it is a ``DELIVERY``: the target is delivered and
   leaves play for good (never respawned). Elsewhere it is a ``DROP``: the
   target is free again, at the robot's position.
2. picks: a robot not carrying (after phase 1) whose action is
   ``ACTION_PICK`` takes target ``target_id`` if it is free and its centre is
   within ``reach`` of the robot's centre. When several robots pick the same
   target in one step the lowest robot index wins; the others get nothing
   (no event). A target dropped in phase 1 can be picked in phase 2.
3. motion (unicycle): ``v = clip(linear, 0, max_speed)``,
   ``w = clip(angular, -max_turn, max_turn)``; ``theta += w dt`` (wrapped to
   ``[-pi, pi)``), then ``x += v cos(theta) dt``, ``y += v sin(theta) dt``;
   ``x`` and ``y`` are clipped to ``[r, W - r]`` and ``[r, H - r]`` (walls
   stop a robot without turning it); with ``world.obstacles`` a robot is then
   pushed out of any obstacle wall it entered (``World._push_out_of_walls``).
   A carried target sits at its carrier's centre.
4. collisions: a ``COLLISION`` event (``robot`` < ``other``) for every pair
   whose centres come within ``2 r`` after the motion and were not in
   contact after the previous step. Robots are not blocked physically: they
   pass through each other; collisions are only counted. (Avoidance is the
   brain's business.)

Events come in phase order, and within a phase by robot index (collision
pairs by ``robot`` then ``other``). Phases 1 and 2 use the poses of the
start of the step, the ones the robots observed.

Sensing: :meth:`World.observations`
-----------------------------------
For each robot: its pose, its carried target and that target's colour, the
FREE targets within ``sensing_range`` (centre to centre, ``<=``), nearest
first, ties by target id, and the other robots within ``robot_sensing_range``,
nearest first, ties by index. All values are Python ints and floats.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ephem_core.messages import (
    ACTION_DROP,
    ACTION_NONE,
    ACTION_PICK,
    COLLISION,
    DELIVERY,
    DROP,
    NO_TARGET,
    PICKUP,
    ROBOT_MISSING,
    ROBOT_REJOINED,
    Command,
    Observation,
    WorldEvent,
    WorldState,
)

from ephem_core.arena import OBSTACLE_THICKNESS
from ephem_core.batch import ObservationBatch
from ephem_core.config.world import WorldConfig
from ephem_core.neighbours import BRUTE_MAX_PAIRS, query_radius, squared_distances
from ephem_world.motion import _clip, push_out_of_walls, sample_outside, wrap_angle
from ephem_world.sensing import sense

FREE, CARRIED, DELIVERED = 0, 1, 2

_IDLE = (0.0, 0.0, float(ACTION_NONE), float(NO_TARGET))


class World:
    """The arena state and its step function (see the module docstring)."""

    def __init__(self, config: WorldConfig, rng: np.random.Generator):
        self.config = config
        c = config
        n, counts = c.n_robots, c.target_counts
        self._zones = np.array([c.zone_bounds(k) for k in range(4)], dtype=np.float64)

        self.target_colour = np.repeat(np.arange(4, dtype=np.int64), counts)
        self.target_x, self.target_y = self._sample_outside_zones(rng, c.n_targets)
        self.target_status = np.full(c.n_targets, FREE, dtype=np.int8)
        self.target_carrier = np.full(c.n_targets, -1, dtype=np.int64)

        self.robot_x, self.robot_y = self._sample_outside_zones(rng, n)
        self.robot_theta = rng.uniform(-math.pi, math.pi, n)
        self.carrying = np.full(n, NO_TARGET, dtype=np.int64)

        self._delivered = np.zeros(4, dtype=np.int64)
        self._everyone = np.ones(n, dtype=bool)  # `present` of a step with every command given
        self._everyone.flags.writeable = False
        self._present = self._everyone.copy()
        self._pair_d2: tuple[bytes, np.ndarray] | None = None  # robot_distances' cache: (poses, matrix)
        walls = config.arena.obstacles
        self._walls = np.array(walls, dtype=np.float64) if walls else None  # (k, 4) centre lines
        self._contacts = self._contact_keys()

    # ----------------------------------------------------------- placement

    def _sample_outside_zones(self, rng: np.random.Generator, k: int) -> tuple[np.ndarray, np.ndarray]:
        return sample_outside(rng, k, self.config.spawn_bounds(), lambda x, y: self.zone_of(x, y) < 0)

    # ------------------------------------------------------------ geometry

    def in_zone(self, colours: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Element-wise: is ``(x, y)`` in the closed zone of ``colours``?"""
        b = self._zones[np.asarray(colours, dtype=np.int64)]
        return (b[..., 0] <= x) & (x <= b[..., 2]) & (b[..., 1] <= y) & (y <= b[..., 3])

    def zone_of(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Element-wise colour of the zone containing ``(x, y)``, -1 outside all zones.

        Where two zones touch (``2 zone_size == arena side``) the lower colour wins.
        """
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        out = np.full(x.shape, -1, dtype=np.int64)
        for colour in (3, 2, 1, 0):
            x0, y0, x1, y1 = self._zones[colour]
            out[(x0 <= x) & (x <= x1) & (y0 <= y) & (y <= y1)] = colour
        return out

    # ---------------------------------------------------------------- counts

    @property
    def n_robots(self) -> int:
        return int(self.robot_x.size)

    @property
    def n_targets(self) -> int:
        return int(self.target_x.size)

    @property
    def n_free(self) -> int:
        return int(np.count_nonzero(self.target_status == FREE))

    @property
    def n_carried(self) -> int:
        return int(np.count_nonzero(self.target_status == CARRIED))

    @property
    def n_delivered(self) -> int:
        return int(self._delivered.sum())

    def delivered_counts(self) -> list[int]:
        """Cumulative deliveries per colour (R, G, Y, B)."""
        return self._delivered.tolist()

    def all_delivered(self) -> bool:
        return bool(np.all(self.target_status == DELIVERED))

    # --------------------------------------------------------------- sensing

    def observations(self, step: int, knowledge_expected: int) -> list[Observation]:
        """One observation per robot, of the current state (see the module docstring)."""
        return self.sense(step, knowledge_expected).observations()

    def sense(self, step: int, knowledge_expected: int) -> ObservationBatch:
        """Every robot's observation as flat arrays (``ephem_world.sensing``), for the batch transport."""
        return sense(self, step, knowledge_expected)

    # ------------------------------------------------------------------ step

    def apply(self, step: int, commands: Sequence[Command | None]) -> list[WorldEvent]:
        """Apply one command per robot (``None`` = missing) and return the step's events."""
        n = self.n_robots
        if len(commands) != n:
            raise ValueError(f"expected {n} commands (one per robot), got {len(commands)}")
        step = int(step)
        events: list[WorldEvent] = []
        present, lin, ang, action, want = self._read_commands(commands)
        self._presence(step, present, events)
        acting = bool(action.any())  # ACTION_NONE is 0: without a pick or a drop, phases 1 and 2 do nothing
        if acting:
            self._drops(step, action, events)
            self._picks(step, action, want, events)
        self._move(lin, ang)
        self._collisions(step, events)
        return events

    def _read_commands(self, commands: Sequence[Command | None]) -> tuple[np.ndarray, ...]:
        """(present, linear, angular, action, target id) per robot; a non-finite speed reads as 0."""
        n = self.n_robots
        # One flat list: numpy reads it 3-4 times faster than a list of 4-tuples (same values).
        # The common case (everyone present, finite speeds, no pick or drop) skips what would
        # find nothing: at N = 50 numpy's per-call cost is most of the step.
        flat: list[float] = []
        missing = 0
        for command in commands:
            if command is None:
                flat += _IDLE
                missing += 1
            else:
                flat += (command.linear, command.angular, command.action, command.target_id)
        cmd = np.array(flat, dtype=np.float64).reshape(n, 4)
        present = np.fromiter((cm is not None for cm in commands), dtype=bool, count=n) if missing else self._everyone
        lin, ang = cmd[:, 0], cmd[:, 1]
        # A non-finite speed makes the sum non-finite (an overflow of finite ones only takes the slow path).
        if not math.isfinite(sum(flat)):
            finite = np.isfinite(cmd[:, :2])
            lin = np.where(finite[:, 0], lin, 0.0)
            ang = np.where(finite[:, 1], ang, 0.0)
        return present, lin, ang, cmd[:, 2], cmd[:, 3]

    def _presence(self, step: int, present: np.ndarray, events: list[WorldEvent]) -> None:
        """(0) presence transitions."""
        if present is self._present:
            return
        changed = (present != self._present).nonzero()[0]
        for i in changed.tolist():
            kind = ROBOT_REJOINED if present[i] else ROBOT_MISSING
            events.append(WorldEvent(step, kind, robot=i))
        self._present = present

    def _drops(self, step: int, action: np.ndarray, events: list[WorldEvent]) -> None:
        """(1) drops and deliveries."""
        rx, ry, carrying = self.robot_x, self.robot_y, self.carrying
        droppers = ((action == ACTION_DROP) & (carrying >= 0)).nonzero()[0]
        if not droppers.size:
            return
        tids = carrying[droppers]
        cols = self.target_colour[tids]
        delivered = self.in_zone(cols, rx[droppers], ry[droppers])
        self.target_status[tids] = np.where(delivered, DELIVERED, FREE).astype(np.int8)
        self.target_x[tids] = rx[droppers]
        self.target_y[tids] = ry[droppers]
        self.target_carrier[tids] = -1
        carrying[droppers] = NO_TARGET
        self._delivered += np.bincount(cols[delivered], minlength=4)
        for i, t, col, d in zip(droppers.tolist(), tids.tolist(), cols.tolist(), delivered.tolist(), strict=True):
            kind = DELIVERY if d else DROP
            events.append(WorldEvent(step, kind, robot=i, target=t, colour=col))

    def _picks(self, step: int, action: np.ndarray, want: np.ndarray, events: list[WorldEvent]) -> None:
        """(2) picks, lowest robot index wins a contested target."""
        carrying, status, reach = self.carrying, self.target_status, self.config.reach
        pickers = ((action == ACTION_PICK) & (carrying < 0) & (want >= 0) & (want < self.n_targets)).nonzero()[0]
        if not pickers.size:
            return
        tg = want[pickers].astype(np.int64)
        dx = self.robot_x[pickers] - self.target_x[tg]
        dy = self.robot_y[pickers] - self.target_y[tg]
        ok = (status[tg] == FREE) & (dx * dx + dy * dy <= reach * reach)
        pickers, tg = pickers[ok], tg[ok]
        _, first = np.unique(tg, return_index=True)  # pickers ascending: first = lowest index
        first.sort()
        pickers, tg = pickers[first], tg[first]
        status[tg] = CARRIED
        self.target_carrier[tg] = pickers
        carrying[pickers] = tg
        cols = self.target_colour[tg]
        for i, t, col in zip(pickers.tolist(), tg.tolist(), cols.tolist(), strict=True):
            events.append(WorldEvent(step, PICKUP, robot=i, target=t, colour=col))

    def _move(self, lin: np.ndarray, ang: np.ndarray) -> None:
        """(3) motion; _clip is np.clip on these finite values, without its Python-level overhead."""
        c = self.config
        v = _clip(lin, 0.0, c.max_speed)
        w = _clip(ang, -c.max_turn, c.max_turn)
        theta = wrap_angle(self.robot_theta + w * c.dt)
        r = c.robot_radius
        self.robot_theta = theta
        self.robot_x = rx = _clip(self.robot_x + v * np.cos(theta) * c.dt, r, c.arena_width - r)
        self.robot_y = ry = _clip(self.robot_y + v * np.sin(theta) * c.dt, r, c.arena_height - r)
        if self._walls is not None:
            rx, ry = self._push_out_of_walls(self._walls)
        carrying = self.carrying
        carriers = (carrying >= 0).nonzero()[0]
        if carriers.size:
            held = carrying[carriers]
            self.target_x[held] = rx[carriers]
            self.target_y[held] = ry[carriers]

    def _collisions(self, step: int, events: list[WorldEvent]) -> None:
        """(4) collisions: contacts that are new since the previous step."""
        n = self.n_robots
        keys = self._contact_keys()
        prev = self._contacts
        if keys.size:
            if prev.size:
                pos = np.minimum(np.searchsorted(prev, keys), prev.size - 1)
                new = keys[prev[pos] != keys]
            else:
                new = keys
            for i, j in zip((new // n).tolist(), (new % n).tolist(), strict=True):
                events.append(WorldEvent(step, COLLISION, robot=i, other=j))
        self._contacts = keys

    def _push_out_of_walls(self, walls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Obstacle walls are solid (``ephem_world.motion.push_out_of_walls``); ``walls`` are the world's."""
        self.robot_x, self.robot_y = push_out_of_walls(self.robot_x, self.robot_y, walls,
                                                       self.config.robot_radius + OBSTACLE_THICKNESS / 2.0)
        return self.robot_x, self.robot_y

    def _contact_keys(self) -> np.ndarray:
        """Sorted keys ``i * n + j`` (``i < j``) of robot pairs within ``2 r``."""
        n = self.n_robots
        x, y = self.robot_x, self.robot_y
        radius = 2.0 * self.config.robot_radius
        d2 = self.robot_distances()
        if d2 is not None:
            # The pairs query_radius would keep (d2 <= radius^2, i != j), found in row-major
            # order, so their keys come out sorted already.
            i, j = (d2 <= radius * radius).nonzero()
            upper = i < j
            return i[upper].astype(np.int64, copy=False) * n + j[upper]
        nb = query_radius(x, y, x, y, radius, exclude_self=True)
        upper = nb.query < nb.item
        return np.sort(nb.query[upper] * n + nb.item[upper])

    def robot_distances(self) -> np.ndarray | None:
        """Squared distances between the robots (n x n, ``grid.squared_distances``), or None for large n.

        None when n x n exceeds ``grid.BRUTE_MAX_PAIRS``, where the grid
        search replaces brute force. The contacts at the end of a step and the
        sensing at the start of the next one look at the same poses, so the
        matrix is kept until a pose changes (compared bit for bit, which also
        catches poses changed in place).
        """
        x, y = self.robot_x, self.robot_y
        n = x.size
        if n == 0 or n * n > BRUTE_MAX_PAIRS:
            return None
        poses = x.tobytes() + y.tobytes()
        if self._pair_d2 is not None and self._pair_d2[0] == poses:
            return self._pair_d2[1]
        d2 = squared_distances(x, y, x, y)
        self._pair_d2 = (poses, d2)
        return d2

    # ---------------------------------------------------------------- state

    def state(self, step: int) -> WorldState:
        """A snapshot for ``/world/state`` (flat lists of Python numbers)."""
        pose = np.column_stack((self.robot_x, self.robot_y, self.robot_theta)).ravel()
        txy = np.column_stack((self.target_x, self.target_y)).ravel()
        return WorldState(
            step=int(step),
            robot_pose=pose.tolist(),
            carrying=self.carrying.tolist(),
            target_xy=txy.tolist(),
            target_colours=self.target_colour.tolist(),
            target_status=self.target_status.tolist(),
            delivered=self._delivered.tolist(),
        )
