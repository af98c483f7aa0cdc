# Something that happened in the world (world -> /world/events).

uint8 PICKUP=1
uint8 DELIVERY=2
uint8 COLLISION=3
uint8 ROBOT_MISSING=4
uint8 ROBOT_REJOINED=5
uint8 DROP=6

uint8[16] mac               # per-trial authentication code over the rest of the message (docs/robustness.md); zeros in bags
uint32 step
uint8 kind
int32 robot        # robot index, -1 for none
int32 other        # second robot (COLLISION), -1 otherwise
int32 target       # target id, -1 for none
uint8 colour       # target colour, 255 for none
