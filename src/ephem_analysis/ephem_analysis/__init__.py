"""ephem_analysis: bags (write, recover, read), metrics, statistics, the report, the viewer and the movie.

Imports only ephem_core. ``record_node`` and ``view_node`` are its ROS shell;
everything else runs without rclpy (analysing a folder of bags needs no ROS).
"""

from ephem_core.lazy import lazy_exports

_EXPORTS = {
    "BagWriter": "ephem_analysis.bags",
    "MetricsAccumulator": "ephem_analysis.metrics",
    "analyze_run": "ephem_analysis.analyze",
    "iter_messages": "ephem_analysis.bags",
    "read_bag": "ephem_analysis.bags",
    "read_info": "ephem_analysis.bags",
    "render_movie": "ephem_analysis.movie",
}
__all__ = sorted(_EXPORTS)
__getattr__ = lazy_exports(__name__, _EXPORTS)
