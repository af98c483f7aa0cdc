# The study's defaults (BRIEF Table 1) and the calibrated world.
# Calibrated against the KT-BT reference logs (docs/calibration.md,
# bench/calibrate.py): changed values say why, with the figure each one moves.
# Units: metres, seconds, iterations (one iteration = world.dt = 0.01 s).
# Every experiment file `extends` this one and overrides parts of it.
description: ephem defaults
world:
  arena_width: 20.0      # m
  arena_height: 20.0     # m
  zone_size: 3.0         # m, side of each corner zone
  dt: 0.01               # s per iteration
  max_speed: 0.55        # m/s (was 1.0); calibrated, = brain.cruise_speed: scales every delivery
                         # time ~1/v (0.45 -> 0.65 m/s: EL 50 % 6750 -> 4900, NL 90 % 27750 -> 18850)
  max_turn: 3.0          # rad/s
  robot_radius: 0.15     # m
  sensing_range: 3.0     # m, targets and robots seen within this (was 2.0); calibrated: a longer
                         # range shortens the search, so NL (search-limited) gains more than EL
                         # (carry-limited): sets the EL/NL ratio (2 -> 4.5 m: NL 90 % 24250 -> 20525)
  reach: 0.3             # m, pick-up distance
  target_counts: [25, 25, 25, 25]   # R, G, Y, B
  state_period: 100      # iterations between /world/state messages
brain:
  sharing: true
  comm_range: 0.9        # m (was 5.0); calibrated: how often a query finds a knower in range,
                         # i.e. EL's Knowledge% growth and with it EL's foragers (0.6 -> 1.35 m:
                         # Knowledge% at 1k 53 -> 62, EL 50 % 6700 -> 4975); 5 m filled every
                         # size-2 memory within 100 iterations, the reference takes ~10000
  query_timeout: 500     # iterations (the reference logs' value, not tuned)
  cruise_speed: 0.55     # m/s, walking, fetching and carrying speed (was 1.0); calibrated, see
                         # world.max_speed
  walk_turn_period: 10   # iterations between random-walk turn-rate draws (was 100); calibrated:
                         # shorter = straighter walk (less circling over the same ground), which
                         # shortens NL's tail (10 -> 30: NL 90 % 22175 -> 29375; at 100 some NL
                         # trials do not reach 90 % in 40000 iterations)
  memory_duration: 20000 # iterations
  memory_size: 4         # learned subtrees
  eviction: oldest       # oldest | lru | reject
  check_period: 100      # iterations
trial:
  iterations: 20000
  robots: {I: 45, M: 5}
  trials: 10
  base_seed: 1
