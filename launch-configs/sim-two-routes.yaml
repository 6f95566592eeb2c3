# sim-two-routes: replanning on observed presence on maps/two-routes.yaml. The simulated Spot
# (the cameras, noise and follower of sim-killian.yaml) plans the north route past tag 301,
# finds it absent (only 302 is on the wall here), declares it so, replans with the LEPD
# conditioned on that, and turns back to the south route past 302.
#
#   brule run launch-configs/sim-two-routes.yaml --realtime false
#
# Same schema as sim-killian.yaml, which documents every key (`presence:` included) at length.
# Set planner.replan_on_observation to false to see the plan-once robot drive on to the goal
# on odometry alone.

name: sim-two-routes

map: ../maps/two-routes.yaml

robot:
  kind: sim
  start: null
  start_position_std_m: 0.1
  start_heading_std_rad: 0.05

cameras:
  - {name: frontleft, rate_hz: 4, mount: {x_m: 0.40, y_m: 0.05, yaw_rad: 0.45}, hfov_rad: 1.7}
  - {name: frontright, rate_hz: 4, mount: {x_m: 0.40, y_m: -0.05, yaw_rad: -0.45}, hfov_rad: 1.7}
  - {name: left, rate_hz: 4, mount: {x_m: 0.0, y_m: 0.12, yaw_rad: 1.5708}, hfov_rad: 1.7}
  - {name: right, rate_hz: 4, mount: {x_m: 0.0, y_m: -0.12, yaw_rad: -1.5708}, hfov_rad: 1.7}
  - {name: back, rate_hz: 4, mount: {x_m: -0.45, y_m: 0.0, yaw_rad: 3.1416}, hfov_rad: 1.7}

detection:
  kind: oracle
  family: tag36h11
  tag_size_m: 0.2
  decimate: 1.0
  threads: 1
  max_range_m: 2.5
  max_frame_age_s: 0.5
  queue_depth: 1

planner:
  kind: brule
  max_components: 128
  seed: 0
  timeout_s: null
  goal: null
  replan_on_observation: true

presence:
  detection_probability: 0.9
  false_positive_rate: 0.01
  declare_present_at: 0.99
  declare_absent_at: 0.01

model:
  preset: simulated                 # the simulated robot's noise, matched to the world (sim-killian.yaml documents every key)

estimation:
  masked_ids: []
  gate_chi2_2dof: 13.82

execution:
  follower: turn_then_drive
  control_rate_hz: 20
  command_timeout_s: 0.6
  node_tolerance_m: 0.3
  turn_then_drive:
    turn_tolerance_rad: 0.15
    re_turn_angle_rad: 0.6
    drive_speed_mps: 0.25
    target_clip_m: 1.0
    turn_gain_per_s: 1.5
    max_turn_radps: 0.8
    steer_gain_per_s: 1.0
    approach_distance_m: 0.0
  rpp:
    desired_linear_mps: 0.5
    lookahead_m: 0.6
    velocity_scaled_lookahead: false
    lookahead_time_s: 1.5
    min_lookahead_m: 0.3
    max_lookahead_m: 0.9
    min_turning_radius_m: 0.9
    regulated_min_speed_mps: 0.25
    approach_distance_m: 0.6
    min_approach_speed_mps: 0.05
    rotate_to_heading_min_angle_rad: 0.785
    rotate_to_heading_exit_angle_rad: 0.2
    rotate_to_heading_angular_radps: 1.8
    rotate_gain_per_s: 2.0
  goal:
    goal_tolerance_m: 0.3
    goal_exit_tolerance_m: 0.45
    settle_time_s: 0.5
  progress:
    required_movement_radius_m: 0.5
    required_rotation_rad: 0.5
    movement_time_allowance_s: 10.0
  limits:
    max_linear_mps: 0.5
    max_reverse_mps: 0.0
    max_angular_radps: 1.0
    max_linear_accel_mps2: 0.5
    max_angular_accel_radps2: 2.0
  watchdog:
    max_odometry_age_s: 0.5
    max_camera_age_s: 1.0
    max_estimate_age_s: 0.5
    max_future_s: 0.05
    abort_after_s: 10.0

sim:
  presence: {kind: given, present_ids: [300, 302, 303]}
  tag_height_m: 0.5
  tag_facings: []
  physics:
    physics_rate_hz: 100
    odometry_rate_hz: 50
    actuation: {linear_scale_std: 0.05, linear_std_mps: 0.01, angular_scale_std: 0.05, angular_std_radps: 0.01}
    # odometry, oracle: left out = the model's (matched; see sim-killian.yaml)
    faults: []
    max_duration_s: 600

run:
  realtime: true
  seed: 0
  log: null
  progress_interval_s: 10
  log_images: false
