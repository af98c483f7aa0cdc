# ephem's earlier model, for comparisons with the reference's (the defaults): a 20 m arena with corner
# zones and the speed and ranges fitted to the shared logs, and the earlier exchange rules (answers from
# any knower in range, no wait or cooldown, forgetting by subtree age, sensing whatever is in view,
# smooth steering). An experiment that extends this file runs that model; one that extends
# defaults.yaml runs the reference's. The keys are ephem_core.config's EARLIER_WORLD and
# OPEN_WINDOW_MODEL (tests/config checks that they agree).
description: ephem's earlier (open-window) model
extends: defaults.yaml
world:
  arena_width: 20.0
  arena_height: 20.0
  zone_size: 3.0
  zone_margin: 0.0
  spawn_size: null
  dt: 0.01
  max_speed: 0.7
  max_turn: 3.0
  robot_radius: 0.15
  sensing_range: 0.5
  robot_sensing_range: 0.5
  reach: 0.3
brain:
  answers: any_knower
  wait_iterations: 0
  cooldown_iterations: 0
  query_timeout: 500
  query_repeat_period: 20
  forgetting: subtree_age
  ask_when_full: false
  eviction: oldest
  sensing: in_view
  motion: smooth
  comm_range: 1.0
  avoid_distance: 0.4
  deliver_radius: 0.75
  pick_reach: 0.25
