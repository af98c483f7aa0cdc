# A robot's knowledge, published on /robot_<i>/knowledge whenever it changes.
# Bit c of a mask is colour c (KnowledgeQuery.RED..BLUE).

uint8[16] mac               # per-trial authentication code over the rest of the message (docs/robustness.md); zeros in bags
uint32 step
uint32 seq                  # the robot's number for this state: 0, 1, 2, ... in the order it made them (a gap is a lost state)
string robot
string kind                 # I, M, R, G, Y or B
uint8 innate_mask           # colours known from birth (never forgotten)
uint8 learned_mask          # colours held as grafted subtrees
int64[4] learned_at         # step each learned colour was grafted, -1 when not held
string event                # what changed: graft, forget, evict, reject, duplicate, spawn,
                            # borrow, release (qra), buffer, buffer_expire, buffer_evict (ebu)
uint8 event_colour          # colour the event concerns, 255 for none
string reason               # for reject: why (parser error or protocol rule); for graft: direct, passive or buffered
uint32 queries_sent
uint32 responses_sent
uint32 grafted              # = learned_direct + learned_buffered + learned_passive
uint32 forgotten            # pruned for age (memory duration)
uint32 evicted              # pruned for room (memory size)
uint32 rejected             # responses refused (bad string, unsolicited, ...)
uint32 duplicates           # responses whose subtree was already held
uint32 learned_direct       # grafts of answers to this robot's own queries
uint32 learned_buffered     # grafts from the ebu buffer, without asking
uint32 learned_passive      # grafts of overheard answers to others' queries (eu)
uint32 borrowed             # subtrees taken for one encounter only (qra)
uint32 released             # borrowed subtrees dropped after their encounter (qra)
uint32 overheard            # overheard subtrees put into the buffer (ebu)
uint32 buffer_dropped       # buffer entries expired or evicted (ebu)
uint8 buffer_mask           # colours in the buffer now (ebu)
