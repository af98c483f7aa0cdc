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
from ephem_world.grid import query_radius

if TYPE_CHECKING:
    from ephem_world.world import World

FREE = 0


def sense(world: World, step: int, knowledge_expected: int) -> ObservationBatch:
    c = world.config
    rx, ry = world.robot_x, world.robot_y
    n = world.n_robots

    free = np.flatnonzero(world.target_status == FREE)
    tn = query_radius(rx, ry, world.target_x[free], world.target_y[free], c.sensing_range)
    tid = free[tn.item]
    rn = query_radius(rx, ry, rx, ry, c.sensing_range, exclude_self=True)

    carrying = world.carrying
    held = carrying >= 0
    colour_of_held = np.full(n, NO_COLOUR, dtype=np.int64)
    colour_of_held[held] = world.target_colour[carrying[held]]
    # int64 throughout: the ROS conversion narrows to the message's types
    # (batch_convert); inproc reads the arrays as they are.
    return ObservationBatch(
        step=int(step),
        knowledge_expected=int(knowledge_expected),
        pose=np.column_stack((rx, ry, world.robot_theta)).ravel(),
        carrying=carrying,
        carrying_colour=colour_of_held,
        target_offsets=tn.offsets,
        target_ids=tid,
        target_colours=world.target_colour[tid],
        target_xy=np.column_stack((world.target_x[tid], world.target_y[tid])).ravel(),
        robot_offsets=rn.offsets,
        robot_xy=np.column_stack((rx[rn.item], ry[rn.item])).ravel(),
    )
