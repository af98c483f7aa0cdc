"""ephem_bringup: the in-process engine, the swarm launcher and the sweep runner (imports every other package)."""
