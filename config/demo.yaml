# A short trial for the quick start and the tests: 10 robots, 2000 iterations.
description: short demo trial
extends: defaults.yaml
world:
  arena_width: 10.0
  arena_height: 10.0
  zone_size: 2.0
  target_counts: [8, 8, 8, 8]
  max_speed: 1.0       # a lively demo: faster than the calibrated 0.7 m/s
  sensing_range: 3.0   # m; and far-sighted (the calibrated 0.5 m makes a 2000-iteration demo too quiet)
brain:
  comm_range: 3.0      # m; the calibrated 1.0 m makes a 2000-iteration demo too quiet
trial:
  iterations: 2000
  robots: {I: 8, M: 2}
  trials: 1
conditions:
  demo: {}
