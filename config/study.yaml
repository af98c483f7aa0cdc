# The study of Sarma, Parasuraman and Pidaparti (2022): memory duration and
# memory size against the baseline, plus a no-sharing floor (NL).
description: ephemeral knowledge sharing study, 11 conditions x 10 trials
extends: defaults.yaml
conditions:
  T1K:  {brain: {memory_duration: 1000}}
  T2K:  {brain: {memory_duration: 2000}}
  T5K:  {brain: {memory_duration: 5000}}
  T10K: {brain: {memory_duration: 10000}}
  T20K: {brain: {memory_duration: 20000}}
  M1:   {brain: {memory_size: 1}}
  M2:   {brain: {memory_size: 2}}
  M3:   {brain: {memory_size: 3}}
  M4:   {brain: {memory_size: 4}}
  BL:   {trial: {robots: {I: 0, M: 50}}}
  NL:   {brain: {learning_mode: none}}   # no interaction (brain.sharing is false)
