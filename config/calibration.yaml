# The two reference configurations whose logs ephem ships (data/reference/ktbt), to compare the
# default model with the reference simulator (docs/calibration.md; nothing is fitted to them).
# Run: python bench/calibrate.py (table ours vs reference, docs/calibration/calibration.png).
description: calibration against the KT-BT reference simulator
extends: defaults.yaml
conditions:
  EL_25_25:
    trial: {robots: {I: 25, M: 25}}
    brain: {memory_duration: 20000, memory_size: 2}
  NL:
    trial: {robots: {I: 0, M: 0, R: 10, G: 10, Y: 10, B: 10}, iterations: 40000}
    world: {target_counts: [45, 18, 19, 18]}
    brain: {learning_mode: none}
