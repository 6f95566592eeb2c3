# sim-killian: the paper's real-world trial (Killian Court, Spot) on the simulated robot.
#
#   brule run launch-configs/sim-killian.yaml [--planner brule|brule-e|brm-optimistic]
#             [--seed N] [--log run.mcap] [--realtime true|false]
#
# Every key is documented in place: meaning, unit, default (the value used when the key is
# left out). Unknown keys are errors; so are missing files and any number outside its range:
# every number must be finite, and rates are at most 10 kHz, durations at most a day, coordinates
# within 1e6 m, angles within 100 rad (README.md, "Limits", has the table). Relative
# paths are relative to this file. The same schema serves sim-grid.yaml and spot-xavier.yaml.

# A name for logs and the summary. Required.
name: sim-killian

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
  - {name: frontleft, rate_hz: 4, mount: {x_m: 0.40, y_m: 0.05, yaw_rad: 0.45}, hfov_rad: 1.7}
  - {name: frontright, rate_hz: 4, mount: {x_m: 0.40, y_m: -0.05, yaw_rad: -0.45}, hfov_rad: 1.7}
  - {name: left, rate_hz: 4, mount: {x_m: 0.0, y_m: 0.12, yaw_rad: 1.5708}, hfov_rad: 1.7}
  - {name: right, rate_hz: 4, mount: {x_m: 0.0, y_m: -0.12, yaw_rad: -1.5708}, hfov_rad: 1.7}
  - {name: back, rate_hz: 4, mount: {x_m: -0.45, y_m: 0.0, yaw_rad: 3.1416}, hfov_rad: 1.7}

detection:
  # apriltag (libapriltag on the pixels) or oracle (the simulation's geometric detections with
  # the noise of sim.physics.oracle; sim only). Default oracle.
  kind: oracle
  # AprilTag family: tag36h11 or tagStandard41h12 (Spot used tagStandard41h12). Default
  # tag36h11.
  family: tag36h11
  # Tag size = edge of the black border square, m (not the paper size). Default 0.2.
  tag_size_m: 0.2
  # Quad decimation of the detector (1 = full resolution; 2 halves the work). Default 1.
  decimate: 1.0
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
  # Replan during the run when a landmark's presence is declared from what the cameras see
  # (beyond the paper): the LEPD is conditioned on every declaration and the planner plans
  # again from the current estimate; the robot switches to the new plan (no stop when its
  # first leg agrees, else it turns at once). How presence is inferred: `presence:` below.
  # Default false (plan once, as the paper).
  replan_on_observation: false
  # A replan is adopted only if its expected size (from the current estimate, the LEPD
  # conditioned on the declarations) is below this fraction of carrying on with the current
  # plan, in (0, 1]. Default 0.9.
  replan_adopt_fraction: 0.9
  # ... and below it by at least this much (probability outside the goal box), in [0, 1].
  # Default 0 (the fraction alone decides).
  replan_adopt_margin: 0.0

# The robot model: how the robot's odometry drifts and how noisy its range/bearing measurements
# are, as the estimator (EKF-SLAM) and the planner (BRULE's transfer functions) both believe it.
# One model for both, so the planner predicts the robot that drives. The simulated world
# (sim.physics.odometry / sim.physics.oracle) is this model unless sim.physics says otherwise
# (a deliberate mismatch, named in the run summary); `brule trial --odometry-drift-scale K`
# scales only the world. Keys left out take the preset's value; the run summary prints the
# model in force and which keys came from the preset.
model:
  # simulated (the built-in simulated robot's noise; the values below), spot_reference (the
  # authors' Spot estimator, brule-reference.md section 10: heading noise 10-100x below the
  # simulator's, so against it the filter is overconfident) or paper_simulation (the paper's
  # simulation models). Default simulated.
  preset: simulated
  odometry:
    # Process noise over an increment of arc length s (m) in dt (s), body frame at its end:
    # diag(a^2 s + p^2 dt, c^2 s + p^2 dt, h^2 s + hs^2 dt).
    # a: along-track, m/sqrt(m). c: cross-track, m/sqrt(m). p: position per time, m/sqrt(s).
    along_track_noise_m_per_sqrt_m: 0.02
    cross_track_noise_m_per_sqrt_m: 0.02
    position_noise_m_per_sqrt_s: 0.0
    # h: heading per distance, rad/sqrt(m). hs: heading per time, rad/sqrt(s).
    heading_noise_rad_per_sqrt_m: 0.001
    heading_noise_rad_per_sqrt_s: 0.001
  range_bearing:
    # Std of one detection's range from base_link, m, and bearing, rad (both > 0).
    range_noise_std_m: 0.05
    bearing_noise_std_rad: 0.01
    # Detections closer than this are not used (poor linearisation), m.
    min_range_m: 0.1
  # Random walk of each mapped tag's position, m/sqrt(s) per axis (0: tags do not move).
  landmark_noise_m_per_sqrt_s: 0.0
  # Probability that a present tag in a camera's view and range is detected, in (0, 1]: the
  # planner's expected information scales with it (1 = the paper's model).
  detection_probability: 1.0

# Presence inference, used when planner.replan_on_observation is true (src/estimation/
# presence.rs). Evidence is counted once per look: a look of a tag opens at the first frame of
# any camera that may see it and closes once the robot has moved look_distance_m or turned
# look_angle_rad; it is detected or missed, weighed with the probability v that the tag was in
# view (marginalised over the pose uncertainty). A detection counts only if it fits the mapped
# tag (innovation gate); one that does not is logged as unexplained and makes its look
# inconclusive. The posterior is the joint one over the LEPD (a mutex or latent cause is
# respected both ways). Past a threshold the tag is declared present or absent, for good, and
# the planner is asked for a new plan, adopted only if better than carrying on (planner.
# replan_adopt_*). Masked tags (estimation.masked_ids) are never declared present.
presence:
  # Probability that a present tag in view is detected during one look, in (0, 0.999999].
  # Default 0.9 (below 1: one missed look is not proof of absence).
  detection_probability: 0.9
  # Probability that an absent tag is reported, where the map puts it, during one look, in
  # (0, detection_probability).
  # Default 0.01.
  false_positive_rate: 0.01
  # Declare present at a posterior of at least this, in [0.5, 0.999999]. Default 0.99.
  declare_present_at: 0.99
  # Declare absent at a posterior of at most this, in [0.000001, 0.5]. Default 0.01.
  declare_absent_at: 0.01
  # A new look needs the robot this far from where the last one opened, m. Default 0.5.
  look_distance_m: 0.5
  # ... or turned this much, rad. Default 0.1745 (10 degrees).
  look_angle_rad: 0.1745
  # A detection is evidence only within this squared Mahalanobis distance of the mapped tag
  # (chi-square, 2 dof). Default 13.82 (the 0.999 quantile).
  detection_gate_chi2: 13.82
  # Declare nothing while the estimator's NIS check says the noise model does not fit (its
  # predictions of what should be visible, and the planner's of a new route, are then wrong).
  # Default true.
  pause_when_model_misfits: true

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
  # The simulated detector's failures: each true detection lost with miss_rate per frame, and
  # with false_positive_rate per frame one report of a random mapped id at a random range and
  # bearing in the camera's view. Both in [0, 1]. Default 0 each (a perfect detector).
  detection: {miss_rate: 0.0, false_positive_rate: 0.0}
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
    # Actuation lag: a velocity command acts this long after its stamp (for as long as it
    # would have), s, 0 to 2. `brule simulate --actuation-lag-s` overrides it. Default 0.
    actuation_lag_s: 0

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
