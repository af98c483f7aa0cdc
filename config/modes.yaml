# The learning-modes study: the five modes of brain.learning_mode
# (docs/brain.md) x two memory settings, 45 I + 5 M robots (the defaults),
# plus the five modes on a single-colour mix (10 each of R, G, Y, B robots,
# 100 targets) with unlimited memory. Results: docs/results/modes/.
#   U    unlimited memory (memory_duration and memory_size null: KT-BT's -1)
#   T5K  the paper's T5K at size 4: 5000 iterations, 4 colours (innate included)
# The ebu buffer is the same in every condition: buffer_duration 2000, buffer_size 2
# (the defaults); eviction oldest.
description: learning modes, 5 modes x 2 memory settings x 10 trials, plus a single-colour mix
extends: defaults.yaml
conditions:
  none_U:   {brain: {learning_mode: none, memory_duration: null, memory_size: null}}
  qra_U:    {brain: {learning_mode: qra, memory_duration: null, memory_size: null}}
  qru_U:    {brain: {learning_mode: qru, memory_duration: null, memory_size: null}}
  eu_U:     {brain: {learning_mode: eu, memory_duration: null, memory_size: null}}
  ebu_U:    {brain: {learning_mode: ebu, memory_duration: null, memory_size: null}}
  none_T5K: {brain: {learning_mode: none, memory_duration: 5000, memory_size: 4}}
  qra_T5K:  {brain: {learning_mode: qra, memory_duration: 5000, memory_size: 4}}
  qru_T5K:  {brain: {learning_mode: qru, memory_duration: 5000, memory_size: 4}}
  eu_T5K:   {brain: {learning_mode: eu, memory_duration: 5000, memory_size: 4}}
  ebu_T5K:  {brain: {learning_mode: ebu, memory_duration: 5000, memory_size: 4}}
  mix_none: {brain: {learning_mode: none, memory_duration: null, memory_size: null},
             trial: {robots: {I: 0, M: 0, R: 10, G: 10, Y: 10, B: 10}}}
  mix_qra:  {brain: {learning_mode: qra, memory_duration: null, memory_size: null},
             trial: {robots: {I: 0, M: 0, R: 10, G: 10, Y: 10, B: 10}}}
  mix_qru:  {brain: {learning_mode: qru, memory_duration: null, memory_size: null},
             trial: {robots: {I: 0, M: 0, R: 10, G: 10, Y: 10, B: 10}}}
  mix_eu:   {brain: {learning_mode: eu, memory_duration: null, memory_size: null},
             trial: {robots: {I: 0, M: 0, R: 10, G: 10, Y: 10, B: 10}}}
  mix_ebu:  {brain: {learning_mode: ebu, memory_duration: null, memory_size: null},
             trial: {robots: {I: 0, M: 0, R: 10, G: 10, Y: 10, B: 10}}}
