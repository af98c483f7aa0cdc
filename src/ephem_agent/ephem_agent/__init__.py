"""ephem_agent: the robot brain (pure, both backends) and its ROS shell, the agent node.

The brain's modules (brain, behaviours, codec, subtree, memory, trees,
fast_tick, link) import no rclpy; ``agent_node``, ``agents_main`` and
``demo_exchange`` are the ROS shell.
"""

from ephem_core.lazy import lazy_exports

_EXPORTS = {
    "Brain": "ephem_agent.brain",
    "EphemeralMemory": "ephem_agent.memory",
    "parse": "ephem_agent.codec",
    "serialize": "ephem_agent.codec",
}
__all__ = sorted(_EXPORTS)
__getattr__ = lazy_exports(__name__, _EXPORTS)
