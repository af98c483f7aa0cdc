# The trial of docs/viewer/demo.gif: config/demo.yaml (10 robots, 2000
# iterations) with a world state every 20 iterations, so the movie has 101
# frames instead of 21. Rendered with (docs/viewer.md):
#   swarm --config docs/viewer/demo_movie.yaml --out runs/movie
#   analyze --movie docs/viewer/demo.gif --movie-fps 12 runs/movie/demo_trial00
description: demo trial with frequent world states (the viewer's GIF)
extends: ../../config/demo.yaml
world:
  state_period: 20
conditions:
  demo: {}
