# The two reference configurations of ../shared/reference/ktbt-simdata,
# used to calibrate the world's defaults (docs/calibration.md).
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
