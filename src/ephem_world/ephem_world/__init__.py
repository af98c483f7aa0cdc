"""ephem_world: the arena (pure: grid, world, the world's side of lockstep) and its ROS shell (world node, markers).

``grid``, ``world``, ``lockstep`` and ``markers`` import no rclpy (markers
imports the ROS message classes only inside the functions that build them).
"""

from ephem_core.lazy import lazy_exports

_EXPORTS = {
    "World": "ephem_world.world",
    "WorldRunner": "ephem_world.lockstep",
    "build_markers": "ephem_world.markers",
}
__all__ = sorted(_EXPORTS)
__getattr__ = lazy_exports(__name__, _EXPORTS)
