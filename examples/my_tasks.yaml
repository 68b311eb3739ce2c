# An example user task file: two datasets of one's own, one task each, on top of the
# benchmark's own registry. Paths are relative to this file.
#
#   python -m benchmark --tasks-file examples/my_tasks.yaml validate
#   python -m benchmark --tasks-file examples/my_tasks.yaml scenarios grid2x2 --build --validate
#   python -m benchmark --tasks-file examples/my_tasks.yaml run --profile smoke \
#       --tasks 'grid2x2/*' --methods Expert CFM-default BC
#
# The first build of each dataset records its files' sha256 in my_tasks.lock.json beside
# this file; every later build verifies them.
schema_version: 1
extends: builtin          # the shipped tasks, their defaults and base_seed come first

datasets:
  tiny-copy:
    cityflow: ../datasets/tiny        # a CityFlow folder: one *roadnet*.json, one flow .json
    description: "The tiny test scenario, read as a user's CityFlow folder"
  grid2x2:
    sumo:                             # a native SUMO scenario
      net: sumo-grid2x2/grid.net.xml
      routes: sumo-grid2x2/routes.rou.xml
    description: "2x2 signalised grid made with netgenerate + randomTrips (PROVENANCE.md)"

tasks:
  tiny-copy/trajectory-v1:
    dataset: tiny-copy
    protocol: trajectory
    expert: idm
    description: "Trajectory imitation on a user's CityFlow folder (ceiling control)."
    profiles:                          # the flows last 240 s / 300 s: shorter horizons
      smoke: {horizon: 30}
      ci: {horizon: 200}
      paper: {horizon: 240}

  grid2x2/trajectory-v1:
    dataset: grid2x2
    protocol: trajectory
    expert: idm
    description: "Trajectory imitation on a native SUMO 2x2 grid (ceiling control)."
    profiles:
      smoke: {horizon: 30}
      ci: {horizon: 200}
      paper: {horizon: 420}
