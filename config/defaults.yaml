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
  max_speed: 0.7        # m/s (was 0.55), = brain.cruise_speed; calibrated (docs/calibration.md): scales
                         # every time ~1/v and the rate of sightings (queries) ~v
  max_turn: 3.0          # rad/s
  robot_radius: 0.15     # m
  sensing_range: 0.5     # m, targets and robots seen within this (was 3.0); calibrated: the reference's
                         # query rate (25 I robots ask 4 times in the first 100 iterations, 67 times
                         # in 12700) is that of robots that see a target only within ~0.5 m (3 m:
                         # 104 queries); with it, NL's search sets NL's times (0.4 m: NL 50 % +40 %)
  reach: 0.3             # m, pick-up distance
  target_counts: [25, 25, 25, 25]   # R, G, Y, B
  state_period: 100      # iterations between /world/state messages
brain:
  sharing: true
  comm_range: 1.0        # m (was 0.9), 3.3 robot diameters; calibrated: with the open window a query is
                         # answered when a knower comes within this range in its 500 iterations:
                         # P = 1 - exp(-density x (pi r^2 + 2 r v 5 s)) = 60 % (the reference's
                         # responses per query) at r ~ 1 m; 1.5 m: 52 responses, Knowledge% 5k 71
  query_timeout: 500     # iterations a query stays open (the reference logs' value, not tuned)
  query_repeat_period: 20 # iterations between announcements of an open query (resolution, not tuned)
  ask_when_full: false   # the reference never replaces a learned subtree (learned == responses)
  cruise_speed: 0.7      # m/s, walking, fetching and carrying speed (was 0.55); calibrated, see
                         # world.max_speed
  walk_turn_period: 10   # iterations between random-walk turn-rate draws (was 100); calibrated:
                         # shorter = straighter walk (less circling over the same ground), which
                         # shortens NL's tail (10 -> 30: NL 90 % 22175 -> 29375; at 100 some NL
                         # trials do not reach 90 % in 40000 iterations)
  memory_duration: 20000 # iterations; null: never forgotten
  memory_size: 4         # colours known at most, innate included (k innate: 4 - k learned); null: no limit
  eviction: oldest       # oldest | lru | reject
  check_period: 100      # iterations
trial:
  iterations: 20000      # the most a trial runs
  stop_at_delivered: null # percent: stop at the first 100 iterations with this share delivered (KT-BT's Target % Stop)
  robots: {I: 45, M: 5}
  trials: 10
  base_seed: 1
