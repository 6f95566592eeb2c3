# spot-ros2: BRULE on a Boston Dynamics Spot through its public ROS 2 driver, unchanged
# (bdaiinstitute/spot_ros2, ROS 2 Humble, Fast DDS), with brule on the NVIDIA Xavier NX the
# robot carries (or any computer on the robot's network).
#
#   brule run launch-configs/spot-ros2.yaml [--map SITE.yaml] [--log run.mcap]
#   (a Humble build: cargo build --release --no-default-features --features humble)
#
# What this config expects of the driver, and why:
#   spot_name:=spot       launch argument: topics under /spot (ros.namespace below) and frames
#                         named spot/odom, spot/body, spot/<camera>_fisheye.
#   frame_prefix          driver config key: leave it unset (the driver then prefixes frames
#                         with `<spot_name>/`); if you set it, set ros.frame_prefix to match.
#   rgb_cameras           driver config key: true (the default) sends bgr8, false mono8; both
#                         are accepted (reduced to grey), so either works.
#   image_rate            driver config key: 5 Hz or more for the body cameras (cameras[i].rate_hz;
#                         the watchdog holds the robot when a camera is silent for 1 s).
#   depth off             driver config keys publish_depth / publish_depth_registered: false;
#                         brule reads no depth, and five 16UC1 streams load a 6-core Xavier NX.
#   auto_claim, auto_power_on, auto_stand
#                         leave them false: brule calls claim, power_on and stand itself
#                         (ros.spot_setup) once its inputs are live, and sit and release at the
#                         end (ros.spot_release). Register the E-Stop first (see README).
# The driver holds each cmd_vel for 0.125 s: brule republishes at execution.control_rate_hz
# (20 Hz, every 50 ms), so a command never lapses while the robot is meant to move, and the
# robot stops within 0.125 s of brule falling silent.
#
# Calibration and mounts come from the robot: each camera's intrinsics from its live
# CameraInfo (calibration: camera_info; the driver publishes the rectified pinhole K with
# plumb_bob, D = 0) and its 3-D mount from /tf_static (extrinsics: tf; spot/body ->
# spot/<camera>_fisheye, rolled as Spot's body cameras are). brule waits for both within
# ros.startup_timeout_s and names what is missing. The planner's fields of view follow the
# mounts. The robot model starts at the authors' Spot values: fit this robot's with
# `brule calibrate --against innovations` on a first logged drive (README, "On a real Spot").
#
# Every key is documented in sim-killian.yaml; unknown keys, missing files and numbers out of
# range are errors naming this file and the key. Relative paths are relative to this file.

name: spot-ros2                     # name for logs and the summary (required)
map: ../maps/killian.yaml           # the site: landmarks, roadmap, LEPD, start and goal (--map overrides)

robot:
  kind: ros
  start: null                       # estimator prior mean; null = the map's scenario start
  start_position_std_m: 0.1         # prior position std, m
  start_heading_std_rad: 0.05       # prior heading std, rad

# Spot's five body cameras. Camera id = index in this list. Topics are relative: they resolve
# in ros.namespace (/spot), as the driver's do. rate_hz is the driver's image_rate.
cameras:
  - {name: frontleft, calibration: camera_info, extrinsics: tf, rate_hz: 5, image_topic: camera/frontleft/image}
  - {name: frontright, calibration: camera_info, extrinsics: tf, rate_hz: 5, image_topic: camera/frontright/image}
  - {name: left, calibration: camera_info, extrinsics: tf, rate_hz: 5, image_topic: camera/left/image}
  - {name: right, calibration: camera_info, extrinsics: tf, rate_hz: 5, image_topic: camera/right/image}
  - {name: back, calibration: camera_info, extrinsics: tf, rate_hz: 5, image_topic: camera/back/image}

detection:
  kind: apriltag
  family: tagStandard41h12          # the paper's tags
  tag_size_m: 0.072                 # black border edge, m
  decimate: 1.0                     # 2 halves the work on the Xavier, at some range
  threads: 1                        # detector threads per camera
  max_range_m: 2.5                  # detections beyond are dropped, m (the Spot trial's)
  max_frame_age_s: 0.5              # frames older than this when a detector is free are dropped, s
  queue_depth: 1                    # frames queued per camera; more are dropped and counted

planner:
  kind: brule
  max_components: 128
  seed: 0
  timeout_s: 120                    # planning time limit, s
  goal: null                        # null = the map's scenario goal
  replan_on_observation: false

model:
  preset: spot_reference            # the authors' Spot values until `brule calibrate` fits this robot's

estimation:
  masked_ids: []
  gate_chi2_2dof: 13.82

execution:
  follower: turn_then_drive
  control_rate_hz: 20               # cmd_vel every 50 ms: well inside the driver's 0.125 s hold
  command_timeout_s: 0.25           # our own expiry of a command (brule's executor), s
  node_tolerance_m: 0.3
  turn_then_drive:
    drive_speed_mps: 0.25
    max_turn_radps: 0.6
  goal:
    goal_tolerance_m: 0.3
  progress:
    movement_time_allowance_s: 15.0
  limits:                           # Spot walks up to 1.6 m/s and turns up to about 1 rad/s;
    max_linear_mps: 0.5             # a trial among people stays well below
    max_reverse_mps: 0.0            # never walk backwards blind
    max_angular_radps: 0.6
    max_linear_accel_mps2: 0.5
    max_angular_accel_radps2: 1.0
  watchdog:
    max_odometry_age_s: 0.5         # the driver publishes odometry at about 50 Hz
    max_camera_age_s: 1.0
    max_estimate_age_s: 0.5
    max_future_s: 0.1               # stamps ahead tolerated: the driver's computer's clock (chrony)
    abort_after_s: 10.0

ros:
  distro: humble                    # the driver runs Humble: build with --features humble
  domain_id: null                   # null = ROS_DOMAIN_ID, else 0: the driver's
  networks: [127.0.0.1]             # add the Xavier's address on the robot's network when the
                                    # driver runs on another computer
  namespace: /spot                  # = the driver's spot_name; relative topics resolve here
  node_name: brule
  frame_prefix: spot/               # = the driver's frame prefix (`<spot_name>/`)
  odom_topic: odometry              # /spot/odometry, spot/odom -> spot/body
  odom_frame: odom
  base_frame: body
  map_frame: map                    # ours: brule publishes map -> spot/odom
  cmd_vel_topic: cmd_vel            # /spot/cmd_vel, geometry_msgs/Twist
  cmd_vel_kind: twist
  tf_static_topic: /tf_static       # the driver's camera mounts
  spot_setup: claim_power_stand     # call claim, power_on, stand before the first command
  spot_release: sit_release         # call sit, release after the final stop
  service_timeout_s: 20             # per driver service call, s (power-on takes up to ~10 s)
  service_mapping: enhanced         # Fast DDS's request/reply mapping
  startup_timeout_s: 20             # inputs, calibration and mounts must arrive within, s
  estimate_topic: /brule/estimate
  plan_topic: /brule/plan
  detections_topic: /brule/tag_detections
  diagnostics_topic: /diagnostics
  publish_tf: true                  # map -> spot/odom (only one node may)
  max_image_bytes: 1048576          # 640x480 bgr8 is 921,600 B
  sensor_reliability: best_effort   # matches the driver's reliable writers
  sensor_queue_depth: 2

run:
  realtime: true
  seed: 0
  log: null                         # MCAP run log (--log)
  progress_interval_s: 5
  log_images: false
