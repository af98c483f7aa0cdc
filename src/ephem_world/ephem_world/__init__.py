"""ephem_world: the arena (pure numpy core: config, seeding, grid, world) and its ROS shell.

The core modules import neither rclpy nor any ROS package.
"""
