# The world's effective configuration on /world/config (reliable, transient-local: latched), published
# before step 0 and signed like every ephem message: agents and recorder compare it with their own and
# refuse to start on a difference, naming the keys (docs/robustness.md).

uint8[16] mac       # per-trial authentication code over the rest of the message; zeros without a key
string fingerprint  # ephem_core.config.fingerprint.fingerprint of the config below
string config       # JSON: TrialSpec.to_dict(), the trial's effective configuration
