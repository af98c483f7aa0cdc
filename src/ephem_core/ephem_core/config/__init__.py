"""The configuration model: brain, world, trial and experiment settings, validated once."""
