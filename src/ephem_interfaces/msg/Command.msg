# Robot i's action for step `step` (robot -> /robot_<i>/command).

uint8 ACTION_NONE=0
uint8 ACTION_PICK=1
uint8 ACTION_DROP=2

uint8[16] mac               # per-trial authentication code over the rest of the message (docs/robustness.md); zeros in bags
uint32 step
geometry_msgs/Twist velocity   # linear.x [m/s] and angular.z [rad/s] of a unicycle
uint8 action
int32 target_id                # target to pick (ACTION_PICK), -1 otherwise
uint32 knowledge_sent          # knowledge messages this robot published in `step`
uint32 states_published        # KnowledgeStates this robot has published so far (the next one's seq)
