# A lockstep peer's acknowledgement of a step (world --lockstep-peer NODE, docs/lockstep.md):
# the world applies step `step`'s commands only once every peer it waits for has sent this.

string node                 # the peer's node name, as given to --lockstep-peer
uint32 step                 # the /clock step the peer is done with
