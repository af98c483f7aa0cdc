"""ROS 2 helpers shared by every node: QoS profiles, Fast DDS's memory profile, spinning, message conversion,
parameters, the graph (who publishes and reads what), signed publishers and checked subscriptions (auth), and
the step timeline's marks (timeline, for bench/step_timeline.py): the only rclpy code in ephem_core."""

__all__ = ["auth", "batch_convert", "convert", "fastdds_profile", "graph", "params", "qos", "spin", "timeline"]
