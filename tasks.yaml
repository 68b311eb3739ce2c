# LearnSim Bench task registry.
#
# Each entry under `tasks` is one benchmark task: everything about an experiment except the
# method. Read and strictly validated by benchmark/tasks.py (`load_tasks()`): unknown keys,
# wrong types and unknown names are errors that name this file, the line and the field.
#
#   id          `<dataset>/<name>-v<N>` (the mapping key); the prefix equals `dataset`.
#               Never change what a published id means: add `-v1` instead.
#   dataset     benchmark/datasets.py (hz1 hz2 hz3 gd la) or a built-in scenario (tiny).
#               Your own datasets go in a task file of your own that says `extends: builtin`
#               and declares them under `datasets:` (README, "Adding a scenario").
#   control     ceiling  the paper's semantics (CityFlow's getNextSpeed): an action is a desired
#                        speed that SUMO's safety layer caps (no-collision speed, red lights,
#                        right of way, the dynamics); see benchmark/env/core.py. The -v1 tasks.
#               direct   the action is applied as is, SUMO's checks off: collisions and red
#                        lights are counted, not prevented (beyond the paper). The -v0 tasks.
#               A task that does not say means direct, so older files keep their meaning;
#               the defaults below say ceiling, so every -v0 task here states direct.
#   protocol    trajectory        imitate expert trajectories; RMSE of position and speed
#                                 (paper Table 1).
#               reward-recovery   the expert optimises the hand-crafted reward; score is the
#                                 true reward the learned policy reaches (paper Table 2).
#               dynamics-transfer as reward-recovery, but scored after switching to
#                                 `transfer_dynamics` (paper Table 3).
#               generalization    fit on `dataset`, scored as trajectory on `test_dataset`
#                                 (beyond the paper; benchmark/protocols/generalization.py).
#   test_dataset generalization only: the dataset evaluated on (validated as `dataset`;
#               another one). hz-bctyc08 and hz-qcyn07 are the two extra Hangzhou scenarios.
#   expert      idm | idm-hetero | krauss-sanity | reward-optimal (the reward protocols, and
#               only they, use reward-optimal).
#   step_length simulated seconds per step.
#   dynamics    max acceleration / deceleration (m/s^2) the environment lets a policy use;
#               the paper's 2 / 4 (Sec. 5.4).
#   metrics     names from benchmark/metric_registry.py; `primary` ranks methods.
#   profiles    smoke (seconds, "does it run"), ci (the regression run), paper (full scale):
#                 horizon    simulated seconds used for demonstrations and evaluation
#                 seeds      repetitions. paper: 9, the fewest with which a paper table's claims
#                            can hold: each is an exact sign-flip test over the seeds (smallest
#                            p 2^-n), Holm-corrected over the table's family of about 20
#                            claims (2^-9 < 0.05 / 20 < 2^-8; benchmark/report/paired.py).
#                            Runs go seed by seed: `run --reps 3` is a cheaper first look.
#                 sim_steps  simulator steps a method may spend training: the one budget
#                            shared by calibration trials and learner rollouts
#                 wall_time  seconds one run (one method, one repetition) may take
#
# `defaults` is merged under every task: task keys win, nested mappings merge key by key,
# lists are replaced whole. Tasks below only state what differs from the defaults.
#
# ci budget: every ci run is capped by wall_time; summed over the tasks and seeds of one
# control track (ceiling or direct) the caps stay under 15 minutes on 2 cores
# (tests/unit/test_tasks.py checks it). Keep it so when adding
# tasks: short horizons (300 s on HZ, 200 s on the larger gd/la networks), 2 seeds.
# The tiny scenario's flow lasts 240 s, which bounds its horizons.
#
# Seeds are not listed here: every stream is derived from base_seed, purpose, task id and
# repetition (benchmark/seeding.py), so no two tasks or repetitions share one.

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
  profiles:
    smoke: {horizon: 60,   seeds: 1, sim_steps: 300,    wall_time: 60}
    ci:    {horizon: 300,  seeds: 2, sim_steps: 3000,   wall_time: 45}
    paper: {horizon: 3600, seeds: 9, sim_steps: 500000, wall_time: 36000}

tasks:
  # ---- Paper Table 1: trajectory imitation (RMSE of position and speed) -----------------
  hz1/trajectory-v0:
    control: direct
    dataset: hz1
    protocol: trajectory
    expert: idm
    description: "HZ-1 trajectory imitation; expert: homogeneous IDM (paper Table 1)."
    paper: {table: 1, column: HZ-1}

  hz2/trajectory-v0:
    control: direct
    dataset: hz2
    protocol: trajectory
    expert: idm
    description: "HZ-2 trajectory imitation; expert: homogeneous IDM (paper Table 1)."
    paper: {table: 1, column: HZ-2}

  hz3/trajectory-v0:
    control: direct
    dataset: hz3
    protocol: trajectory
    expert: idm
    description: "HZ-3 trajectory imitation; expert: homogeneous IDM (paper Table 1)."
    paper: {table: 1, column: HZ-3}

  gd/trajectory-v0:
    control: direct
    dataset: gd
    protocol: trajectory
    expert: idm
    description: "GD 4x4 trajectory imitation; expert: homogeneous IDM (paper Table 1)."
    paper: {table: 1, column: GD}
    profiles:  # 16 signals and ~5x the vehicles of HZ: shorter horizons keep ci in budget
      smoke: {horizon: 30, sim_steps: 150}
      ci:    {horizon: 200, sim_steps: 1000, wall_time: 70}

  la/trajectory-v0:
    control: direct
    dataset: la
    protocol: trajectory
    expert: idm
    description: "LA 1x4 arterial trajectory imitation; expert: homogeneous IDM (paper Table 1)."
    paper: {table: 1, column: LA}
    profiles:  # the LA flow spans 32 min, hence the 1920 s paper horizon
      smoke: {horizon: 30, sim_steps: 150}
      ci:    {horizon: 200, sim_steps: 1000, wall_time: 70}
      paper: {horizon: 1920}

  # ---- Paper Table 2: reward recovery (true reward reached by the learned policy) -------
  hz1/reward-recovery-v0:
    control: direct
    dataset: hz1
    protocol: reward-recovery
    expert: reward-optimal
    description: "HZ-1 reward recovery; expert optimises the hand-crafted reward (paper Table 2)."
    paper: {table: 2, column: HZ-1}
    metrics: {primary: [mean_reward]}

  hz2/reward-recovery-v0:
    control: direct
    dataset: hz2
    protocol: reward-recovery
    expert: reward-optimal
    description: "HZ-2 reward recovery; expert optimises the hand-crafted reward (paper Table 2)."
    paper: {table: 2, column: HZ-2}
    metrics: {primary: [mean_reward]}

  hz3/reward-recovery-v0:
    control: direct
    dataset: hz3
    protocol: reward-recovery
    expert: reward-optimal
    description: "HZ-3 reward recovery; expert optimises the hand-crafted reward (paper Table 2)."
    paper: {table: 2, column: HZ-3}
    metrics: {primary: [mean_reward]}

  gd/reward-recovery-v0:
    control: direct
    dataset: gd
    protocol: reward-recovery
    expert: reward-optimal
    description: "GD 4x4 reward recovery; expert optimises the hand-crafted reward (paper Table 2)."
    paper: {table: 2, column: GD}
    metrics: {primary: [mean_reward]}
    profiles:
      smoke: {horizon: 30, sim_steps: 150}
      ci:    {horizon: 200, sim_steps: 1000, wall_time: 70}

  # ---- Paper Table 3: dynamics transfer (train at 2/4 m/s^2, evaluate at 5/5) ----------
  hz1/dynamics-transfer-v0:
    control: direct
    dataset: hz1
    protocol: dynamics-transfer
    expert: reward-optimal
    description: "HZ-1 reward under new dynamics (accel/decel 2/4 -> 5/5 m/s^2; paper Table 3)."
    paper: {table: 3, column: HZ-1}
    transfer_dynamics: {accel: 5.0, decel: 5.0}
    metrics: {primary: [mean_reward]}

  hz2/dynamics-transfer-v0:
    control: direct
    dataset: hz2
    protocol: dynamics-transfer
    expert: reward-optimal
    description: "HZ-2 reward under new dynamics (accel/decel 2/4 -> 5/5 m/s^2; paper Table 3)."
    paper: {table: 3, column: HZ-2}
    transfer_dynamics: {accel: 5.0, decel: 5.0}
    metrics: {primary: [mean_reward]}

  hz3/dynamics-transfer-v0:
    control: direct
    dataset: hz3
    protocol: dynamics-transfer
    expert: reward-optimal
    description: "HZ-3 reward under new dynamics (accel/decel 2/4 -> 5/5 m/s^2; paper Table 3)."
    paper: {table: 3, column: HZ-3}
    transfer_dynamics: {accel: 5.0, decel: 5.0}
    metrics: {primary: [mean_reward]}

  gd/dynamics-transfer-v0:
    control: direct
    dataset: gd
    protocol: dynamics-transfer
    expert: reward-optimal
    description: "GD 4x4 reward under new dynamics (accel/decel 2/4 -> 5/5 m/s^2; paper Table 3)."
    paper: {table: 3, column: GD}
    transfer_dynamics: {accel: 5.0, decel: 5.0}
    metrics: {primary: [mean_reward]}
    profiles:
      smoke: {horizon: 30, sim_steps: 150}
      ci:    {horizon: 200, sim_steps: 1000, wall_time: 70}

  # ---- Sanity tasks (not in the paper) -------------------------------------------------
  tiny/trajectory-v0:
    control: direct
    dataset: tiny
    protocol: trajectory
    expert: idm
    description: "Tiny built-in scenario, trajectory imitation of IDM: fast end-to-end check."
    profiles:  # the tiny flow lasts 4 min (80 vehicles): ci and paper run all of it
      smoke: {horizon: 30, sim_steps: 150}
      ci:    {horizon: 240, sim_steps: 2400, wall_time: 25}
      paper: {horizon: 240, sim_steps: 60000, wall_time: 3600}

  tiny/reward-recovery-v0:
    control: direct
    dataset: tiny
    protocol: reward-recovery
    expert: reward-optimal
    description: "Tiny scenario, reward recovery: fast end-to-end check of the reward protocols."
    metrics: {primary: [mean_reward]}
    profiles:
      smoke: {horizon: 30, sim_steps: 150}
      ci:    {horizon: 120, sim_steps: 1200, wall_time: 25}
      paper: {horizon: 240, sim_steps: 60000, wall_time: 3600}

  tiny/dynamics-transfer-v0:
    control: direct
    dataset: tiny
    protocol: dynamics-transfer
    expert: reward-optimal
    description: "Tiny scenario, dynamics transfer 2/4 -> 5/5: fast end-to-end check."
    transfer_dynamics: {accel: 5.0, decel: 5.0}
    metrics: {primary: [mean_reward]}
    profiles:
      smoke: {horizon: 30, sim_steps: 150}
      ci:    {horizon: 120, sim_steps: 1200, wall_time: 25}
      paper: {horizon: 240, sim_steps: 60000, wall_time: 3600}

  tiny/krauss-sanity-v0:
    control: direct
    dataset: tiny
    protocol: trajectory
    expert: krauss-sanity
    description: "Tiny scenario, Krauss expert: Krauss calibration must recover it (RMSE ~ 0)."
    profiles:
      smoke: {horizon: 30, sim_steps: 150}
      ci:    {horizon: 240, sim_steps: 2400, wall_time: 25}
      paper: {horizon: 240, sim_steps: 60000, wall_time: 3600}

  hz3/krauss-sanity-v0:
    control: direct
    dataset: hz3
    protocol: trajectory
    expert: krauss-sanity
    description: "HZ-3 calibration-recovery check; expert: Krauss, which calibration can match."

  hz1/idm-hetero-v0:
    control: direct
    dataset: hz1
    protocol: trajectory
    expert: idm-hetero
    description: "HZ-1 trajectory imitation; expert: heterogeneous IDM (per-vehicle parameters)."

  # ---- Real trajectories (the paper's LA data; needs the NGSIM file) --------------------
  la-ngsim/trajectory-v0:
    control: direct
    dataset: la-ngsim
    protocol: trajectory
    expert: ngsim
    description: "LA 1x4 trajectory imitation of the real NGSIM Lankershim drivers (0.1 s records; needs LEARNSIM_NGSIM_CSV)."
    step_length: 0.1
    profiles:  # 0.1 s steps: 10x the steps per simulated second of the other tasks
      smoke: {horizon: 10, sim_steps: 300}
      ci:    {horizon: 60, sim_steps: 3000, wall_time: 25}
      paper: {horizon: 1800, sim_steps: 5000000}

  # ---- Ceiling control (-v1): the paper's Tables 1-3 under the paper's semantics -------
  # Same tasks as -v0 above, but a policy's speed is a ceiling under SUMO's safety layer
  # (defaults.control). These are the paper tables, `nox -s benchmark` and the paper profile.
  hz1/trajectory-v1:
    dataset: hz1
    protocol: trajectory
    expert: idm
    description: "HZ-1 trajectory imitation; expert: homogeneous IDM (paper Table 1); ceiling control (the paper's semantics)."
    paper: {table: 1, column: HZ-1}

  hz2/trajectory-v1:
    dataset: hz2
    protocol: trajectory
    expert: idm
    description: "HZ-2 trajectory imitation; expert: homogeneous IDM (paper Table 1); ceiling control (the paper's semantics)."
    paper: {table: 1, column: HZ-2}

  hz3/trajectory-v1:
    dataset: hz3
    protocol: trajectory
    expert: idm
    description: "HZ-3 trajectory imitation; expert: homogeneous IDM (paper Table 1); ceiling control (the paper's semantics)."
    paper: {table: 1, column: HZ-3}

  gd/trajectory-v1:
    dataset: gd
    protocol: trajectory
    expert: idm
    description: "GD 4x4 trajectory imitation; expert: homogeneous IDM (paper Table 1); ceiling control (the paper's semantics)."
    paper: {table: 1, column: GD}
    profiles:  # 16 signals and ~5x the vehicles of HZ: shorter horizons keep ci in budget
      smoke: {horizon: 30, sim_steps: 150}
      ci:    {horizon: 200, sim_steps: 1000, wall_time: 70}

  la/trajectory-v1:
    dataset: la
    protocol: trajectory
    expert: idm
    description: "LA 1x4 arterial trajectory imitation; expert: homogeneous IDM (paper Table 1); ceiling control (the paper's semantics)."
    paper: {table: 1, column: LA}
    profiles:  # the LA flow spans 32 min, hence the 1920 s paper horizon
      smoke: {horizon: 30, sim_steps: 150}
      ci:    {horizon: 200, sim_steps: 1000, wall_time: 70}
      paper: {horizon: 1920}

  hz1/reward-recovery-v1:
    dataset: hz1
    protocol: reward-recovery
    expert: reward-optimal
    description: "HZ-1 reward recovery; expert optimises the hand-crafted reward (paper Table 2); ceiling control (the paper's semantics)."
    paper: {table: 2, column: HZ-1}
    metrics: {primary: [mean_reward]}

  hz2/reward-recovery-v1:
    dataset: hz2
    protocol: reward-recovery
    expert: reward-optimal
    description: "HZ-2 reward recovery; expert optimises the hand-crafted reward (paper Table 2); ceiling control (the paper's semantics)."
    paper: {table: 2, column: HZ-2}
    metrics: {primary: [mean_reward]}

  hz3/reward-recovery-v1:
    dataset: hz3
    protocol: reward-recovery
    expert: reward-optimal
    description: "HZ-3 reward recovery; expert optimises the hand-crafted reward (paper Table 2); ceiling control (the paper's semantics)."
    paper: {table: 2, column: HZ-3}
    metrics: {primary: [mean_reward]}

  gd/reward-recovery-v1:
    dataset: gd
    protocol: reward-recovery
    expert: reward-optimal
    description: "GD 4x4 reward recovery; expert optimises the hand-crafted reward (paper Table 2); ceiling control (the paper's semantics)."
    paper: {table: 2, column: GD}
    metrics: {primary: [mean_reward]}
    profiles:
      smoke: {horizon: 30, sim_steps: 150}
      ci:    {horizon: 200, sim_steps: 1000, wall_time: 70}

  hz1/dynamics-transfer-v1:
    dataset: hz1
    protocol: dynamics-transfer
    expert: reward-optimal
    description: "HZ-1 reward under new dynamics (accel/decel 2/4 -> 5/5 m/s^2; paper Table 3); ceiling control (the paper's semantics)."
    paper: {table: 3, column: HZ-1}
    transfer_dynamics: {accel: 5.0, decel: 5.0}
    metrics: {primary: [mean_reward]}

  hz2/dynamics-transfer-v1:
    dataset: hz2
    protocol: dynamics-transfer
    expert: reward-optimal
    description: "HZ-2 reward under new dynamics (accel/decel 2/4 -> 5/5 m/s^2; paper Table 3); ceiling control (the paper's semantics)."
    paper: {table: 3, column: HZ-2}
    transfer_dynamics: {accel: 5.0, decel: 5.0}
    metrics: {primary: [mean_reward]}

  hz3/dynamics-transfer-v1:
    dataset: hz3
    protocol: dynamics-transfer
    expert: reward-optimal
    description: "HZ-3 reward under new dynamics (accel/decel 2/4 -> 5/5 m/s^2; paper Table 3); ceiling control (the paper's semantics)."
    paper: {table: 3, column: HZ-3}
    transfer_dynamics: {accel: 5.0, decel: 5.0}
    metrics: {primary: [mean_reward]}

  gd/dynamics-transfer-v1:
    dataset: gd
    protocol: dynamics-transfer
    expert: reward-optimal
    description: "GD 4x4 reward under new dynamics (accel/decel 2/4 -> 5/5 m/s^2; paper Table 3); ceiling control (the paper's semantics)."
    paper: {table: 3, column: GD}
    transfer_dynamics: {accel: 5.0, decel: 5.0}
    metrics: {primary: [mean_reward]}
    profiles:
      smoke: {horizon: 30, sim_steps: 150}
      ci:    {horizon: 200, sim_steps: 1000, wall_time: 70}

  tiny/trajectory-v1:
    dataset: tiny
    protocol: trajectory
    expert: idm
    description: "Tiny built-in scenario, trajectory imitation of IDM: fast end-to-end check under ceiling control."
    profiles:  # the tiny flow lasts 4 min (80 vehicles): ci and paper run all of it
      smoke: {horizon: 30, sim_steps: 150}
      ci:    {horizon: 240, sim_steps: 2400, wall_time: 25}
      paper: {horizon: 240, sim_steps: 60000, wall_time: 3600}

  tiny/reward-recovery-v1:
    dataset: tiny
    protocol: reward-recovery
    expert: reward-optimal
    description: "Tiny scenario, reward recovery: fast end-to-end check of the reward protocols under ceiling control."
    metrics: {primary: [mean_reward]}
    profiles:
      smoke: {horizon: 30, sim_steps: 150}
      ci:    {horizon: 120, sim_steps: 1200, wall_time: 25}
      paper: {horizon: 240, sim_steps: 60000, wall_time: 3600}

  tiny/dynamics-transfer-v1:
    dataset: tiny
    protocol: dynamics-transfer
    expert: reward-optimal
    description: "Tiny scenario, dynamics transfer 2/4 -> 5/5: fast end-to-end check under ceiling control."
    transfer_dynamics: {accel: 5.0, decel: 5.0}
    metrics: {primary: [mean_reward]}
    profiles:
      smoke: {horizon: 30, sim_steps: 150}
      ci:    {horizon: 120, sim_steps: 1200, wall_time: 25}
      paper: {horizon: 240, sim_steps: 60000, wall_time: 3600}

  # ---- Generalization (issue #26, beyond the paper): fit on HZ-1, evaluate elsewhere ----
  # All Hangzhou 1x1 roadnets are byte-identical: hz -> hz tests new demand and sites,
  # hz -> gd a new network. ci: the 15-minute ceiling-track budget (test_tasks.py) had
  # 280 s left for 4 tasks x 2 seeds, hence caps of 30 s (HZ) and 50 s (gd) instead of
  # 45 / 70, and 200 s horizons with 2000 training steps so that the learners' fits fit
  # them; on a busy machine pass --wall-time-scale.
  hz1/generalization-bctyc08-v1:
    dataset: hz1
    test_dataset: hz-bctyc08
    protocol: generalization
    expert: idm
    description: "Fit on HZ-1 (bc-tyc 07:00), evaluate on bc-tyc 08:00 (same site, an hour later, 20 % more vehicles); ceiling control."
    profiles:
      ci: {horizon: 200, sim_steps: 2000, wall_time: 30}

  hz1/generalization-qcyn07-v1:
    dataset: hz1
    test_dataset: hz-qcyn07
    protocol: generalization
    expert: idm
    description: "Fit on HZ-1 (bc-tyc 07:00), evaluate on qc-yn 07:00 (another site, same hour); ceiling control."
    profiles:
      ci: {horizon: 200, sim_steps: 2000, wall_time: 30}

  hz1/generalization-hz3-v1:
    dataset: hz1
    test_dataset: hz3
    protocol: generalization
    expert: idm
    description: "Fit on HZ-1 (bc-tyc 07:00), evaluate on HZ-3 (kn-hz 07:00, less than half the vehicles); ceiling control."
    profiles:
      ci: {horizon: 200, sim_steps: 2000, wall_time: 30}

  hz1/generalization-gd-v1:
    dataset: hz1
    test_dataset: gd
    protocol: generalization
    expert: idm
    description: "Fit on HZ-1 (one intersection, 16 lanes), evaluate on GD 4x4 (16 signals, another network); ceiling control."
    profiles:  # gd is ~5x HZ per step: the gd trajectory tasks' 200 s horizons
      smoke: {horizon: 30, sim_steps: 150}
      ci: {horizon: 200, sim_steps: 2000, wall_time: 50}
