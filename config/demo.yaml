# A short trial for the quick start and the tests: 10 robots, 2000 iterations.
description: short demo trial
extends: defaults.yaml
world:
  arena_width: 10.0
  arena_height: 10.0
  zone_size: 2.0
  zone_margin: 1.0     # zones 1 m from the walls of this small arena (clear of wall avoidance)
  spawn_size: null     # robots and targets anywhere outside the zones
  target_counts: [8, 8, 8, 8]
  sensing_range: 3.0   # m; far-sighted (the reference's 0.7 m makes a 2000-iteration demo in 10 m too quiet)
brain:
  comm_range: 3.0      # m
  deliver_radius: 0.75 # m, within the small zones
trial:
  iterations: 2000
  robots: {I: 8, M: 2}
  trials: 1
conditions:
  demo: {}
