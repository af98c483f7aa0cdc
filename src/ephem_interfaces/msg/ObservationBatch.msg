# Every robot's observation for step `step` in one message (world -> /world/observations).
# The default transport (docs/lockstep.md): each agents process takes its own robots' part.
# Robot i's targets are entries target_offsets[i] .. target_offsets[i+1]-1 of the target
# arrays, its neighbours entries robot_offsets[i] .. robot_offsets[i+1]-1 of robot_xy's pairs.

uint8[16] mac               # per-trial authentication code over the rest of the message (docs/robustness.md); zeros in bags
uint32 step
uint32 knowledge_expected   # knowledge messages sent by all robots in step-1 (lockstep barrier)
uint32[] knowledge_sent     # per robot (by index): messages it sent in step-1, numbered seq 1..n
float64[] pose              # per robot: x, y, theta [m, m, rad]
int32[] carrying            # per robot: id of the carried target, -1 when free
uint8[] carrying_colour     # per robot: colour of the carried target, 255 when free
uint32[] target_offsets     # n+1 entries: where each robot's sensed targets start
int32[] target_ids          # free targets within sensing range, per robot nearest first
uint8[] target_colours
float64[] target_xy         # x0, y0, x1, y1, ... [m]
uint32[] robot_offsets      # n+1 entries: where each robot's sensed robots start (in pairs)
float64[] robot_xy          # other robots within sensing range: x0, y0, ... [m]
