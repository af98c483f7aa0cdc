"""ephem_core: the typed contracts every other ephem package builds on.

Pure Python (no rclpy) except ``ephem_core.ros``, the only place in this
package that imports the ROS client library. The public API is its modules:
errors, domain (colours, robot kinds), messages (one dataclass per .msg),
batch (the batch transport's messages), config, arena, seeding, topics, cli,
palette, progress (an ETA for long commands), domain_ids, lazy, neighbours (fixed-radius
neighbour queries on a uniform grid), integrity (is a recorded trial clean), knowledge_chain
(is each recorded knowledge state one its robot produces there), state_numbers
(the knowledge states' numbers and their gaps), validation
(checks of what comes off the wire), trial_key (the per-trial key and the
messages' authentication code), and ros.
"""

__all__ = ["arena", "batch", "cli", "config", "domain", "domain_ids", "errors", "integrity", "knowledge_chain", "lazy",
           "messages", "neighbours", "palette", "progress", "ros", "seeding", "state_numbers", "topics", "trial_key", "validation"]
