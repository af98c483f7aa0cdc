# The commands of one agents process's robots for step `step` (agents -> /world/commands).
# The default transport (docs/lockstep.md). Entry j of every array belongs to robot robots[j].

uint32 READY=4294967295     # `step` of the hello an agents process repeats until step 0

uint8[16] mac               # per-trial authentication code over the rest of the message (docs/robustness.md); zeros in bags
uint32 step
string host                 # the agents process's node name, e.g. "agents_0_24"
uint32[] robots             # robot indices
float64[] linear            # forward speed [m/s]
float64[] angular           # turn rate, counter-clockwise [rad/s]
uint8[] action              # Command.ACTION_NONE, ACTION_PICK or ACTION_DROP
int32[] target_id           # target to pick (ACTION_PICK), -1 otherwise
uint32[] knowledge_sent     # knowledge messages each robot published in `step`
uint32[] states_published   # KnowledgeStates each robot has published so far (empty in a hello)
