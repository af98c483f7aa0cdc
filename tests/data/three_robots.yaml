# 1 M robot and 2 I robots in a small arena: an I robot meets a target it
# cannot handle, asks, the M robot answers, the I robot grafts.
description: three-robot exchange (tests)
extends: ../../config/defaults.yaml
world:
  arena_width: 6.0
  arena_height: 6.0
  zone_size: 2.0
  zone_margin: 1.0  # zones 1 m from the walls of this small arena (a robot in a zone clears the walls)
  spawn_size: null
  target_counts: [3, 3, 3, 3]
brain:
  answers: any_knower  # the M robot answers even while busy: an exchange within a short trial
  deliver_radius: 0.75  # the small zones (< zone_size / 2)
  comm_range: 100.0
trial:
  iterations: 1500
  robots: {I: 2, M: 1}
  trials: 1
conditions:
  in_range: {}
  out_of_range: {brain: {comm_range: 0.05}}
