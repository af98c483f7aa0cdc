# 200 robots at the study's density (40 m x 40 m, 400 targets) for a short ROS = inproc
# check at scale (tests/ros/test_scale.py). Mostly M robots: an I robot's first steps are
# a burst of queries, each heard by all 200 robot nodes, which is slow over DDS and not
# what this test is about (docs/performance.md); 20 I robots still ask and get answers.
description: two hundred robots (tests)
extends: ../../config/defaults.yaml
world:
  zone_margin: 1.0  # zones 1 m from the walls of this small arena (a robot in a zone clears the walls)
  spawn_size: null
  arena_width: 40.0
  arena_height: 40.0
  target_counts: [100, 100, 100, 100]
trial:
  iterations: 200
  robots: {I: 20, M: 180}
  trials: 1
conditions:
  N200: {}
