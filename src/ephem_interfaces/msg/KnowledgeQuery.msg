# A robot asks the swarm for the subtree that handles one target colour.
# Broadcast on /knowledge/query; robots within communication range that hold
# the subtree answer on /knowledge/response.

uint8 RED=0
uint8 GREEN=1
uint8 YELLOW=2
uint8 BLUE=3

uint8[16] mac               # per-trial authentication code over the rest of the message (docs/robustness.md); zeros in bags
uint32 step        # lockstep iteration in which the query was sent
uint32 seq         # sender's number for this message within its step: 1..n
uint32 query_id    # per-asker query counter; (asker, query_id) is unique
string asker       # asker's robot name, e.g. "robot_7"
float64 x          # asker's position when asking [m]
float64 y
uint8 colour       # the condition asked for (RED..BLUE)
