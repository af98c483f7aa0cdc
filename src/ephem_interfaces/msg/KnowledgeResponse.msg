# A robot answers a KnowledgeQuery with the subtree serialised as a string
# (grammar: docs/stringbt.md). Broadcast on /knowledge/response; the asker
# grafts the first valid one in canonical order, others may eavesdrop.

uint8[16] mac               # per-trial authentication code over the rest of the message (docs/robustness.md); zeros in bags
uint32 step        # lockstep iteration in which the response was sent
uint32 seq         # sender's number for this message within its step: 1..n
uint32 query_id    # the query answered
string responder   # responder's robot name
string asker       # the asker named in the query
float64 x          # responder's position when answering [m]
float64 y
uint8 colour       # the condition (KnowledgeQuery.RED..BLUE)
string subtree     # canonical subtree string, "ephem/1 ..." (docs/stringbt.md)
