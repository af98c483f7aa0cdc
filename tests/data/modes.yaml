# One short trial per learning mode (brain.learning_mode), for the ROS = inproc
# tests (tests/ros/test_modes_ros.py): 6 robots in a small arena, short memory
# and buffer durations, so that each mode's own events happen within the trial.
description: one short trial per learning mode (tests)
extends: ../../config/defaults.yaml
world:
  arena_width: 6.0
  arena_height: 6.0
  zone_size: 2.0
  zone_margin: 1.0  # zones 1 m from the walls of this small arena (a robot in a zone clears the walls)
  spawn_size: null
  target_counts: [4, 4, 4, 4]
brain:
  deliver_radius: 0.75  # the small zones (< zone_size / 2)
  comm_range: 2.5
  memory_duration: 400
  memory_size: 4
  buffer_duration: 300
  buffer_size: 2
trial:
  iterations: 1000
  robots: {I: 5, M: 1}
  trials: 1
conditions:
  none: {brain: {learning_mode: none}}
  qra:  {brain: {learning_mode: qra}}
  qru:  {brain: {learning_mode: qru}}
  eu:   {brain: {learning_mode: eu}}
  # ebu without the wait and cooldown: with them, no robot of this 1000-iteration trial meets a
  # buffered colour while free (the mode works as tested in tests/agent/test_modes.py)
  ebu:  {brain: {learning_mode: ebu, wait_iterations: 0, cooldown_iterations: 0}}
