# sim-grid: the simulated robot crossing the paper-sized grid environment (100 m x 100 m,
# 121 nodes 10 m apart, 100 landmarks in independent, latent, mutex and table groups).
#
#   brule run launch-configs/sim-grid.yaml --realtime false [--planner ...] [--seed N]
#
# Same schema as sim-killian.yaml, which documents every key at length; here each key has a
# one-line note (meaning, unit, default). Unknown keys, missing files and numbers outside their
# range (README.md, "Limits") are errors naming this file and the key. Relative paths are
# relative to this file.

name: sim-grid                      # name for logs (required)
map: ../maps/paper-grid.yaml        # map file (required)

robot:
  kind: sim                         # sim | ros (required)
  start: null                       # {x_m, y_m, heading_rad}; null = map scenario start
  start_position_std_m: 0.5         # prior position std, m (default 0.1)
  start_heading_std_rad: 0.1        # prior heading std, rad (default 0.05)

cameras:                            # camera id = index; mount in base_link; hfov rad; rate Hz
  - {name: front, rate_hz: 2, mount: {x_m: 0.3, y_m: 0.0, yaw_rad: 0.0}, hfov_rad: 2.1}
  - {name: left, rate_hz: 2, mount: {x_m: 0.0, y_m: 0.1, yaw_rad: 1.5708}, hfov_rad: 2.1}
  - {name: right, rate_hz: 2, mount: {x_m: 0.0, y_m: -0.1, yaw_rad: -1.5708}, hfov_rad: 2.1}
  - {name: back, rate_hz: 2, mount: {x_m: -0.3, y_m: 0.0, yaw_rad: 3.1416}, hfov_rad: 2.1}

detection:
  kind: oracle                      # apriltag | oracle (default oracle; oracle = sim only)
  family: tag36h11                  # tag family (default tag36h11)
  tag_size_m: 0.3                   # black border edge, m (default 0.2)
  decimate: 1.0                     # quad decimation (default 1)
  threads: 1                        # detector threads per camera (default 1)
  max_range_m: 5.0                  # detections beyond are dropped, m (paper: 5; default 2.5)
  max_frame_age_s: 1.0              # late frames dropped, s (default 0.5)
  queue_depth: 1                    # frames queued per camera (default 1)

planner:
  kind: brule                       # brule | brule-e | brm-optimistic (default brule)
  max_components: 32                # BRULE K / BRULE-E samples (default 128)
  seed: 0                           # planner seed (default 0)
  timeout_s: 60                     # planning time limit, s (default null = none)
  goal: null                        # {x_m, y_m}; null = map scenario goal
  replan_on_observation: false      # replan when a presence is observed (default false)

model:                              # the robot model of estimator and planner (sim-killian.yaml documents every key)
  preset: paper_simulation          # the paper's simulation models, with the world's drift below written out
  odometry:                         # = the simulated world (no sim.physics.odometry: matched)
    along_track_noise_m_per_sqrt_m: 0.05
    cross_track_noise_m_per_sqrt_m: 0.001
    position_noise_m_per_sqrt_s: 0.0
    heading_noise_rad_per_sqrt_m: 0.001
    heading_noise_rad_per_sqrt_s: 0.0001
  range_bearing: {range_noise_std_m: 0.1, bearing_noise_std_rad: 0.01}   # paper: 0.1 m, 0.01 rad
  landmark_noise_m_per_sqrt_s: 0.0  # the simulated tags do not move

estimation:
  masked_ids: []                    # tag ids the estimator ignores (default [])
  gate_chi2_2dof: 13.82              # innovation gate, chi-square 2 dof (null = none, as the reference; default 13.82)

execution:
  follower: regulated_pure_pursuit  # turn_then_drive | regulated_pure_pursuit (default turn_then_drive)
  control_rate_hz: 20               # Hz (default 20)
  command_timeout_s: 0.6            # command expiry, s (default 0.6)
  node_tolerance_m: 0.5             # intermediate node reached within, m (default 0.3)
  rpp:                              # Nav2 RPP parameters (see sim-killian.yaml for each)
    desired_linear_mps: 1.0         # cruise speed, m/s (default 0.5)
    lookahead_m: 1.5                # lookahead, m (default 0.6)
    velocity_scaled_lookahead: false  # default false
    lookahead_time_s: 1.5           # s (default 1.5)
    min_lookahead_m: 0.5            # m (default 0.3)
    max_lookahead_m: 2.0            # m (default 0.9)
    min_turning_radius_m: 0.9       # m (default 0.9)
    regulated_min_speed_mps: 0.25   # m/s (default 0.25)
    approach_distance_m: 1.0        # m (default 0.6)
    min_approach_speed_mps: 0.05    # m/s (default 0.05)
    rotate_to_heading_min_angle_rad: 0.785  # rad (default 0.785)
    rotate_to_heading_exit_angle_rad: 0.2   # rad (default 0.2)
    rotate_to_heading_angular_radps: 1.0    # rad/s (default 1.8)
    rotate_gain_per_s: 2.0          # 1/s (default 2)
  goal:
    goal_tolerance_m: 0.5           # arrived within, m (default 0.3)
    goal_exit_tolerance_m: 0.75     # hysteresis exit, m (default 0.45)
    settle_time_s: 0.5              # s (default 0.5)
  progress:
    required_movement_radius_m: 0.5 # m (default 0.5)
    required_rotation_rad: 0.5      # rad (default 0.5)
    movement_time_allowance_s: 10.0 # s (default 10)
  limits:
    max_linear_mps: 1.0             # m/s (default 0.5)
    max_reverse_mps: 0.0            # m/s (default 0)
    max_angular_radps: 1.0          # rad/s (default 1)
    max_linear_accel_mps2: 0.5      # m/s^2 (default 0.5)
    max_angular_accel_radps2: 2.0   # rad/s^2 (default 2)
  watchdog:
    max_odometry_age_s: 0.5         # s (default 0.5)
    max_camera_age_s: 2.0           # s; null = cameras not watched (default 1)
    max_estimate_age_s: 0.5         # s (default 0.5)
    max_future_s: 0.05              # s (default 0.05)
    abort_after_s: 10.0             # s; null = hold forever (default 10)

sim:
  presence: {kind: sample, seed: 0} # all_present | given {present_ids} | sample {seed} (required)
  tag_height_m: 0.5                 # m (default 0.5)
  tag_facings: []                   # [{id, facing_rad}]; default: face the nearest node
  physics:
    physics_rate_hz: 50             # Hz (default 100)
    odometry_rate_hz: 25            # Hz (default 50)
    actuation: {linear_scale_std: 0.05, linear_std_mps: 0.01, angular_scale_std: 0.05, angular_std_radps: 0.01}
    # odometry, oracle: left out = the model's (matched)
    faults: []                      # see sim-killian.yaml for the fault kinds (default [])
    max_duration_s: 1200            # s (default 600)

run:
  realtime: true                    # pace to the wall clock (default true; --realtime)
  seed: 0                           # simulation seed (default 0; --seed)
  log: null                         # MCAP run log path (default null; --log)
  progress_interval_s: 20           # progress line interval, s (default 5)
  log_images: false                 # also log raw camera frames (large; default false)
