# The study's defaults (BRIEF Table 1) and the calibrated world.
# Units: metres, seconds, iterations (one iteration = world.dt = 0.01 s).
# Every experiment file `extends` this one and overrides parts of it.
description: ephem defaults
world:
  arena_width: 20.0      # m
  arena_height: 20.0     # m
  zone_size: 3.0         # m, side of each corner zone
  dt: 0.01               # s per iteration
  max_speed: 1.0         # m/s
  max_turn: 3.0          # rad/s
  robot_radius: 0.15     # m
  sensing_range: 2.0     # m, targets and robots seen within this
  reach: 0.3             # m, pick-up distance
  target_counts: [25, 25, 25, 25]   # R, G, Y, B
  state_period: 100      # iterations between /world/state messages
brain:
  sharing: true
  comm_range: 5.0        # m
  query_timeout: 500     # iterations
  memory_duration: 20000 # iterations
  memory_size: 4         # learned subtrees
  eviction: oldest       # oldest | lru | reject
  check_period: 100      # iterations
trial:
  iterations: 20000
  robots: {I: 45, M: 5}
  trials: 10
  base_seed: 1
