"""ROS 2 helpers shared by every node: QoS profiles, spinning, message conversion (the only rclpy code in ephem_core)."""

__all__ = ["batch_convert", "convert", "qos", "spin"]
