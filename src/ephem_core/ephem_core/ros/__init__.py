"""ROS 2 helpers shared by every node: QoS profiles, spinning, message conversion, parameters, the graph (who
publishes and reads what), the lockstep peer's side of ``world --lockstep-peer``: the only rclpy code in
ephem_core."""

__all__ = ["batch_convert", "convert", "graph", "lockstep_peer", "params", "qos", "spin"]
