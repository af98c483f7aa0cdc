"""ephem_core: the typed contracts every other ephem package builds on.

Pure Python (no rclpy) except ``ephem_core.ros``, the only place in this
package that imports the ROS client library.
"""
