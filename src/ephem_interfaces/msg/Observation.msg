# What the world tells robot i at the start of step `step` (world -> /robot_<i>/observation).
# Flat primitive arrays, not nested messages: see docs/interfaces.md.

uint8[16] mac               # per-trial authentication code over the rest of the message (docs/robustness.md); zeros in bags
uint32 step
uint32 knowledge_expected   # knowledge messages sent by all robots in step-1 (lockstep barrier)
uint32[] knowledge_sent     # per robot (by index): messages it sent in step-1, numbered seq 1..n
float64 x                   # own pose [m, m, rad]
float64 y
float64 theta
int32 carrying              # id of the carried target, -1 when free
uint8 carrying_colour       # colour of the carried target, 255 when free
int32[] target_ids          # free targets within sensing range, nearest first
uint8[] target_colours
float64[] target_xy         # x0, y0, x1, y1, ... [m]
float64[] robot_xy          # other robots within sensing range: x0, y0, ... [m]
