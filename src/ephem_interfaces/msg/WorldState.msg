# Snapshot of the arena every K steps (world -> /world/state).

uint8[16] mac               # per-trial authentication code over the rest of the message (docs/robustness.md); zeros in bags
uint32 step
float64[] robot_pose        # x0, y0, theta0, x1, ... [m, m, rad]
int32[] carrying            # per robot: carried target id, -1 when free
float64[] target_xy         # per target: x, y [m]
uint8[] target_colours
uint8[] target_status       # 0 free, 1 carried, 2 delivered
uint32[4] delivered         # cumulative deliveries per colour
