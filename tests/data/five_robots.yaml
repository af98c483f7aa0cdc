# 4 I robots and 1 M robot in a small arena, for the viewer tests
# (tests/viewer): a world state every 10 iterations so frames come often.
description: five-robot viewer trial (tests)
extends: ../../config/defaults.yaml
world:
  arena_width: 8.0
  arena_height: 8.0
  zone_size: 2.0
  zone_margin: 1.0  # zones 1 m from the walls of this small arena (a robot in a zone clears the walls)
  spawn_size: null
  target_counts: [5, 5, 5, 5]
  state_period: 10
brain:
  deliver_radius: 0.75  # the small zones (< zone_size / 2)
  comm_range: 4.0
trial:
  iterations: 1500
  robots: {I: 4, M: 1}
  trials: 1
conditions:
  view: {}
