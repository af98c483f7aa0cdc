"""ephem_bringup: how a trial is run: in one process (engine), as ROS processes (swarm), many at once (sweep).

The only package that imports all the others.
"""

from ephem_core.lazy import lazy_exports

_EXPORTS = {
    "run_trial": "ephem_bringup.engine",
    "run_trial_ros": "ephem_bringup.swarm",
    "run_sweep": "ephem_bringup.sweep",
}
__all__ = sorted(_EXPORTS)
__getattr__ = lazy_exports(__name__, _EXPORTS)
