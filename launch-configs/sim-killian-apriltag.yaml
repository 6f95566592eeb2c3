# sim-killian-apriltag: sim-killian.yaml with AprilTag detection on rendered images instead of
# the oracle. Each camera renders the real tag36h11 patterns of the present tags into a
# 640x480 mono8 fisheye image (ray cast through its calibration), and libapriltag + IPPE pose
# + the range/bearing model turn the pixels into observations (src/runtime/detectors.rs).
#
#   brule run launch-configs/sim-killian-apriltag.yaml [--planner brule|brule-e|brm-optimistic]
#             [--seed N] [--log run.mcap] [--realtime true|false]
#
# Differences from sim-killian.yaml, and why:
# - detection.kind: apriltag, decimate 2 (the Spot experiments' setting; halves the work).
# - every camera's calibration is calib/spot-rig.yaml: Spot's five body cameras (640x480
#   equidistant fisheye, about 1.9 rad wide) with their 3-D extrinsics (front cameras
#   cross-eyed and pitched down 0.35 rad, 0.52 m up). Each camera takes the rig camera of its
#   name; the planar mounts and hfov_rad below are the rig's, so that the oracle geometry of
#   the simulation agrees with the images. The rig's tag sizes are NOT used: every tag is
#   detection.tag_size_m, the size the simulated world prints.
# Everything else is as in sim-killian.yaml; see there for each key.
#
# Every key is documented in place: meaning, unit, default (the value used when the key is
# left out). Unknown keys are errors; so are missing files and any number outside its range:
# every number must be finite, and rates are at most 10 kHz, durations at most a day, coordinates
# within 1e6 m, angles within 100 rad (README.md, "Limits", has the table). Relative
# paths are relative to this file. The same schema serves sim-grid.yaml and spot-xavier.yaml.

# A name for logs and the summary. Required.
name: sim-killian-apriltag

# The map: landmarks (tag ids and positions), roadmap, LEPD, scenario start/goal. Required.
map: ../maps/killian.yaml

robot:
  # sim (the built-in simulated robot) or ros (a robot on ROS 2). Required.
  kind: sim
  # Start pose in the map frame: sim = where the robot really starts; both = the estimator's
  # prior mean. Default (or null): the map's scenario start and start_heading_rad.
  start: null
  # Prior std of the start position, m. Default 0.1.
  start_position_std_m: 0.1
  # Prior std of the start heading, rad. Default 0.05.
  start_heading_std_rad: 0.05

# Cameras, in camera-id order (the id is the index in this list). At least one. Spot's five
# body cameras, reduced to their planar mounts.
cameras:
  # name: for logs and topics. Required.
  # calibration: camera_info YAML with extrinsics (required by the apriltag detector; the
  #   oracle detector does not need it). Default null.
  # rate_hz: frames per second, Hz. Default 5.
  # mount: planar mount in base_link (x_m forward, y_m left, yaw_rad of the optical axis).
  #   Required.
  # hfov_rad: horizontal field of view, rad (visibility of the oracle). Default 1.2.
  # image_topic / camera_info_topic: ROS topics (ros robots only). Default null.
  - {name: frontleft, calibration: ../calib/spot-rig.yaml, rate_hz: 4, mount: {x_m: 0.42, y_m: 0.04, yaw_rad: -0.45}, hfov_rad: 1.9}
  - {name: frontright, calibration: ../calib/spot-rig.yaml, rate_hz: 4, mount: {x_m: 0.42, y_m: -0.04, yaw_rad: 0.45}, hfov_rad: 1.9}
  - {name: left, calibration: ../calib/spot-rig.yaml, rate_hz: 4, mount: {x_m: -0.12, y_m: 0.11, yaw_rad: 1.5708}, hfov_rad: 1.9}
  - {name: right, calibration: ../calib/spot-rig.yaml, rate_hz: 4, mount: {x_m: -0.12, y_m: -0.11, yaw_rad: -1.5708}, hfov_rad: 1.9}
  - {name: back, calibration: ../calib/spot-rig.yaml, rate_hz: 4, mount: {x_m: -0.42, y_m: 0.0, yaw_rad: 3.1416}, hfov_rad: 1.9}

detection:
  # apriltag (libapriltag on the pixels) or oracle (the simulation's geometric detections with
  # the noise of sim.physics.oracle; sim only). Default oracle.
  kind: apriltag
  # AprilTag family: tag36h11 or tagStandard41h12 (Spot used tagStandard41h12). Default
  # tag36h11.
  family: tag36h11
  # Tag size = edge of the black border square, m (not the paper size). Default 0.2.
  tag_size_m: 0.2
  # Quad decimation of the detector (1 = full resolution; 2 halves the work). Default 1.
  decimate: 2.0
  # Detector threads per camera. Default 1.
  threads: 1
  # Detections farther than this are dropped, m (the Spot experiments: 2.5). Default 2.5.
  max_range_m: 2.5
  # A frame older than this when a detector is free is dropped as late (and counted), s.
  # Default 0.5.
  max_frame_age_s: 0.5
  # Frames queued per camera for the detector; more are dropped and counted. Default 1.
  queue_depth: 1

planner:
  # brule, brule-e or brm-optimistic (--planner overrides). Default brule.
  kind: brule
  # BRULE: mixture components kept (K); BRULE-E: samples (the reference: 128 / 100).
  # Default 128.
  max_components: 128
  # Planner RNG seed. Default 0.
  seed: 0
  # Planning time limit, s (null: none, as the reference). Default null.
  timeout_s: null
  # Goal in the map frame, {x_m, y_m}. Default (null): the map's scenario goal.
  goal: null
  # Replan during the run when a mutex/latent landmark's presence is observed (beyond the
  # paper). Default false.
  replan_on_observation: false

model:
  preset: simulated                 # the simulated robot's noise, matched to the world (sim-killian.yaml documents every key)

estimation:
  # Tag ids whose detections the estimator ignores (the reference's ignore list: landmarks
  # "absent" by fiat while physically there). Default [].
  masked_ids: []
  # Reject a detection whose innovation's squared Mahalanobis distance exceeds this (chi-square,
  # 2 dof). null = no gate, as the authors' estimator. Default 13.82 (the 0.999 quantile).
  gate_chi2_2dof: 13.82

execution:
  # turn_then_drive (the reference's executor) or regulated_pure_pursuit (Nav2 RPP).
  # Default turn_then_drive.
  follower: turn_then_drive
  # Control rate, Hz (Nav2: 20). Default 20.
  control_rate_hz: 20
  # Every command expires this long after it is issued; the base stops unless a newer one
  # came, s (Spot examples: 0.6). Default 0.6.
  command_timeout_s: 0.6
  # An intermediate plan node counts as reached within this distance, m (reference 0.3).
  # Default 0.3.
  node_tolerance_m: 0.3
  turn_then_drive:
    # Stop turning in place when the heading error is within this, rad (reference 0.15).
    turn_tolerance_rad: 0.15
    # While driving, turn in place again above this heading error, rad. Default 0.6.
    re_turn_angle_rad: 0.6
    # Driving speed, m/s (reference: distance / 0.25 m/s). Default 0.25.
    drive_speed_mps: 0.25
    # The drive target is clipped this far ahead, m (reference 1). Default 1.
    target_clip_m: 1.0
    # Yaw rate per rad of heading error in place, 1/s. Default 1.5.
    turn_gain_per_s: 1.5
    # Fastest in-place turn, rad/s. Default 0.8.
    max_turn_radps: 0.8
    # Yaw rate per rad of heading error while driving, 1/s. Default 1.
    steer_gain_per_s: 1.0
    # Slow down within this distance of the final node, m (0 = as the reference). Default 0.
    approach_distance_m: 0.0
  rpp:
    # (used when follower is regulated_pure_pursuit; Nav2 names in brackets)
    # Cruise speed, m/s [desired_linear_vel]. Default 0.5.
    desired_linear_mps: 0.5
    # Fixed lookahead, m [lookahead_dist]. Default 0.6.
    lookahead_m: 0.6
    # Scale the lookahead with speed [use_velocity_scaled_lookahead_dist]. Default false.
    velocity_scaled_lookahead: false
    # Lookahead time when scaling, s [lookahead_time]. Default 1.5.
    lookahead_time_s: 1.5
    # Lookahead bounds, m [min_lookahead_dist, max_lookahead_dist]. Defaults 0.3, 0.9.
    min_lookahead_m: 0.3
    max_lookahead_m: 0.9
    # Slow down on arcs tighter than this, m (0 disables) [regulated_linear_scaling_min_radius].
    # Default 0.9.
    min_turning_radius_m: 0.9
    # Curvature regulation floor, m/s [regulated_linear_scaling_min_speed]. Default 0.25.
    regulated_min_speed_mps: 0.25
    # Approach slow-down distance, m [approach_velocity_scaling_dist]. Default 0.6.
    approach_distance_m: 0.6
    # Slowest approach speed, m/s [min_approach_linear_velocity]. Default 0.05.
    min_approach_speed_mps: 0.05
    # Rotate in place above this carrot angle, rad [rotate_to_heading_min_angle]. Default 0.785.
    rotate_to_heading_min_angle_rad: 0.785
    # ... until it is below this, rad (hysteresis, not in Nav2). Default 0.2.
    rotate_to_heading_exit_angle_rad: 0.2
    # In-place yaw rate, rad/s [rotate_to_heading_angular_vel]. Default 1.8.
    rotate_to_heading_angular_radps: 1.8
    # Proportional gain near alignment, 1/s. Default 2.
    rotate_gain_per_s: 2.0
  goal:
    # Arrived within this distance of the goal, m (reference 0.3). Default 0.3.
    goal_tolerance_m: 0.3
    # Once arrived, not arrived again until beyond this, m (hysteresis). Default 0.45.
    goal_exit_tolerance_m: 0.45
    # Stay arrived this long before the goal counts as reached, s. Default 0.5.
    settle_time_s: 0.5
  progress:
    # Progress = moving this far ... m (Nav2 0.5). Default 0.5.
    required_movement_radius_m: 0.5
    # ... or turning this much, rad. Default 0.5.
    required_rotation_rad: 0.5
    # ... within this time, else abort, s (Nav2 10). Default 10.
    movement_time_allowance_s: 10.0
  limits:
    # Speed and acceleration limits (Spot-like walking). Negative values are errors.
    # Forward m/s (default 0.5), reverse m/s (default 0), yaw rad/s (default 1),
    # forward m/s^2 (default 0.5), yaw rad/s^2 (default 2).
    max_linear_mps: 0.5
    max_reverse_mps: 0.0
    max_angular_radps: 1.0
    max_linear_accel_mps2: 0.5
    max_angular_accel_radps2: 2.0
  watchdog:
    # Odometry older than this holds the robot (zero command), s. Default 0.5.
    max_odometry_age_s: 0.5
    # A camera without frames this long holds the robot, s (null: cameras not watched).
    # Default 1.
    max_camera_age_s: 1.0
    # An estimate older than this holds the robot, s. Default 0.5.
    max_estimate_age_s: 0.5
    # Stamps up to this far in the future are tolerated (clock skew), s. Default 0.05.
    max_future_s: 0.05
    # Abort when held this long, s (null: wait forever). Default 10.
    abort_after_s: 10.0

sim:
  # Which tags are on the wall: {kind: all_present}, {kind: given, present_ids: [...]}, or
  # {kind: sample, seed: N} (a draw from the map's LEPD; --seed overrides N). Required.
  # Here: the mutex pair 206/209 drawn per seed, the start tags always there.
  presence: {kind: sample, seed: 0}
  # Height of the tag centres above the floor, m. Default 0.5.
  tag_height_m: 0.5
  # Which way each tag faces, [{id, facing_rad}] in the map frame. Default: every tag faces
  # its nearest roadmap node.
  tag_facings: []
  physics:
    # Physics steps per second, Hz. Default 100.
    physics_rate_hz: 100
    # Odometry messages per second, Hz. Default 50.
    odometry_rate_hz: 50
    # Actuation noise: relative std of achieved speeds (default 0.05 each) and additive std
    # (m/s, rad/s; default 0.01 each), drawn every physics step.
    actuation: {linear_scale_std: 0.05, linear_std_mps: 0.01, angular_scale_std: 0.05, angular_std_radps: 0.01}
    # Odometry drift and oracle noise of the world (sim.physics.odometry: the keys of
    # model.odometry; sim.physics.oracle: {range_noise_std_m, bearing_noise_std_rad}): left
    # out, they are the model's, so drift x1 is matched. Written, they are a deliberate
    # mismatch, which the run summary names.
    # Injected faults, times in s of simulated motion after the start. Kinds:
    #   {kind: camera_blackout, camera: 0 (null = all), start_s, duration_s}
    #   {kind: odometry_freeze, start_s, duration_s}   (repeats the last reading)
    #   {kind: odometry_nan, start_s, duration_s}
    #   {kind: clock_jump, at_s, jump_s}               (the clock jumps; the world does not)
    # Default [].
    faults: []
    # Stop the simulation after this much simulated time, s. Default 600.
    max_duration_s: 600

run:
  # Pace to the wall clock (--realtime overrides; ROS robots are always real time).
  # Default true.
  realtime: true
  # Seed of the simulation noise (--seed overrides). Default 0.
  seed: 0
  # Run log (MCAP) path; null = no log (--log overrides). Default null.
  log: null
  # Progress line interval, s of run time. Default 5.
  progress_interval_s: 10
  # Also log every raw camera frame in the run log (large; the analysis does not need them).
  # Default false.
  log_images: false
