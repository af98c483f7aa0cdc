"""What every robot senses at the start of a step, as one :class:`ObservationBatch` of flat arrays.

The world node publishes the batch as it is (the default transport), and
the in-process engine unpacks it with the same
:meth:`ObservationBatch.observations` that an agents process uses, so both
backends hand their brains identical observations. The rules are
:class:`~ephem_world.world.World`'s (its module docstring, "Sensing").
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ephem_core.batch import ObservationBatch
from ephem_core.messages import NO_COLOUR
from ephem_core.neighbours import BRUTE_MAX_PAIRS, Neighbours, neighbours_within, query_radius, squared_distances

if TYPE_CHECKING:
    from ephem_world.world import World

FREE = 0


def sense(world: World, step: int, knowledge_expected: int) -> ObservationBatch:
    c = world.config
    rx, ry = world.robot_x, world.robot_y
    n = world.n_robots

    free = (world.target_status == FREE).nonzero()[0]
    tn = _near(rx, ry, world.target_x[free], world.target_y[free], c.sensing_range)
    tid = free[tn.item]
    d2 = world.robot_distances()  # shared with the contacts of the step before (same poses)
    if d2 is not None:
        rn = neighbours_within(d2, float(c.robot_sensing_range), exclude_self=True)
    else:
        rn = query_radius(rx, ry, rx, ry, c.robot_sensing_range, exclude_self=True)

    carrying = world.carrying
    if world.n_targets:  # a free robot's -1 reads the last target's colour, which where() discards
        colour_of_held = np.where(carrying >= 0, world.target_colour[carrying], NO_COLOUR)
    else:
        colour_of_held = np.full(n, NO_COLOUR, dtype=np.int64)
    # int64 throughout: the ROS conversion narrows to the message's types
    # (batch_convert); inproc reads the arrays as they are.
    return ObservationBatch(
        step=int(step),
        knowledge_expected=int(knowledge_expected),
        pose=_interleaved(rx, ry, world.robot_theta),
        carrying=carrying,
        carrying_colour=colour_of_held,
        target_offsets=tn.offsets,
        target_ids=tid,
        target_colours=world.target_colour[tid],
        target_xy=_interleaved(world.target_x[tid], world.target_y[tid]),
        robot_offsets=rn.offsets,
        robot_xy=_interleaved(rx[rn.item], ry[rn.item]),
    )


def _near(qx: np.ndarray, qy: np.ndarray, px: np.ndarray, py: np.ndarray, radius: float) -> Neighbours:
    """``query_radius`` (its "auto" choice), skipping its input checks for the world's own float64 arrays."""
    if qx.size and px.size and qx.size * px.size <= BRUTE_MAX_PAIRS:
        return neighbours_within(squared_distances(qx, qy, px, py), float(radius))
    return query_radius(qx, qy, px, py, radius)


def _interleaved(*columns: np.ndarray) -> np.ndarray:
    """``np.column_stack(columns).ravel()``: x0, y0, (theta0,) x1, ... (a quarter of its cost at N = 50)."""
    width = len(columns)
    out = np.empty(width * columns[0].size, dtype=np.float64)
    for k, column in enumerate(columns):
        out[k::width] = column
    return out
