"""ephem_world: the arena (pure numpy core: grid, world, lockstep runner) and its ROS shell (world node, markers).

The core modules import neither rclpy nor any ROS package.
"""
