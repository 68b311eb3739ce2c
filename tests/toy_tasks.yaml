# Tasks of the toy simulation (benchmark/env/toy.py): a pure-numpy test double of the SUMO
# environment, so the contract suite and the runner run end to end without SUMO
# (`nox -s quick`). Loaded by the tests with `load_tasks(path)`; the runner records this path
# in each RunSpec (`tasks_path`). Not in tasks.yaml on purpose: nothing measured on the toy is
# a benchmark result, so its tasks must never enter a sweep, a report or a regression
# reference, and the task registry's pinned lists and ci budget stay the benchmark's own.
# Same schema and defaults as tasks.yaml (benchmark/tasks.py validates it strictly).

schema_version: 1
base_seed: 20210819

defaults:
  control: ceiling
  step_length: 1.0
  dynamics: {accel: 2.0, decel: 4.0}
  metrics:
    primary: [rmse_position, rmse_speed]
    secondary: [collisions, red_light_violations, unfinished_vehicles, mean_travel_time,
                safety_cut_share, onestep_mae]
  # The toy flow has 30 vehicles over 116 s; a 40 s smoke horizon crosses one red phase.
  profiles:
    smoke: {horizon: 40,  seeds: 1, sim_steps: 160,  wall_time: 60}
    ci:    {horizon: 120, seeds: 2, sim_steps: 1200, wall_time: 60}
    paper: {horizon: 150, seeds: 3, sim_steps: 6000, wall_time: 600}

tasks:
  toy/trajectory-v0:
    control: direct
    dataset: toy
    protocol: trajectory
    expert: idm
    description: "Toy chain (test double, no SUMO), trajectory imitation of IDM, direct control."

  toy/trajectory-v1:
    dataset: toy
    protocol: trajectory
    expert: idm
    description: "Toy chain (test double, no SUMO), trajectory imitation of IDM, ceiling control."

  toy/krauss-sanity-v0:
    control: direct
    dataset: toy
    protocol: trajectory
    expert: krauss-sanity
    description: "Toy chain (test double, no SUMO), trajectory imitation of a known Krauss."

  # A heterogeneous expert: where the plugins that need one (Expert-population) show that
  # they keep the contract (tests/contract/test_contract.py picks the first task a plugin
  # supports).
  toy/idm-hetero-v0:
    control: direct
    dataset: toy
    protocol: trajectory
    expert: idm-hetero
    description: "Toy chain (test double, no SUMO), trajectory imitation of a heterogeneous IDM."

  # The same on SUMO's tiny scenario, for the contract's SUMO twin: a test task, not a
  # benchmark one (tasks.yaml has no tiny hetero task; nothing here enters a sweep).
  tiny/idm-hetero-v0:
    control: direct
    dataset: tiny
    protocol: trajectory
    expert: idm-hetero
    description: "Tiny SUMO scenario, trajectory imitation of a heterogeneous IDM (test only)."
