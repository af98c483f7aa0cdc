# The world's end-of-trial announcement on /world/status (reliable, transient-local: latched),
# signed like every ephem message, so that only a process of the trial can end it
# (docs/robustness.md, "Authentication").

uint8[16] mac       # per-trial authentication code over the rest of the message; zeros without a key
string data         # JSON, ephem_core.integrity.trial_end_text: the steps run, of the trial's iterations
