# spot-xavier: BRULE on a Spot with the paper's rig (calibration files, planar mounts, frames
# without a prefix): for a driver remapped to these names. For the public spot_ros2 driver as
# it ships, use spot-ros2.yaml (its names, live calibration, mounts from TF, motion services).
#
#   brule run launch-configs/spot-xavier.yaml [--planner brule|brule-e|brm-optimistic] [--log run.mcap]
#
# Same schema as sim-killian.yaml (which documents every key at length); here each key has a
# note (meaning, unit, default = the value used when the key is left out). Unknown keys,
# missing files and numbers outside their range (README.md, "Limits") are errors naming this
# file and the key. Relative
# paths are relative to this file. The robot runs in real time only (`--realtime false` is
# refused). Ctrl-C stops the robot (zero cmd_vel) and ends the run.
#
# Before a run on the robot: replace calib/spot/*.yaml and the extrinsics in calib/spot-rig.yaml
# with the robot's own calibration (the
# live camera_info is checked against them: frames whose size or intrinsics differ by more
# than 1 % are refused and counted), add the Xavier's LAN address to ros.networks, and make
# sure nothing else publishes TF map -> odom (or set ros.publish_tf: false).

name: spot-xavier                   # name for logs and the summary (required)
map: ../maps/killian.yaml           # map: landmarks, roadmap, LEPD, scenario start/goal (required)

robot:
  kind: ros                         # sim | ros (required)
  start: null                       # estimator prior mean {x_m, y_m, heading_rad}, map frame;
                                    # null = the map's scenario start (default null)
  start_position_std_m: 0.1         # prior position std, m (default 0.1)
  start_heading_std_rad: 0.05       # prior heading std, rad (default 0.05)

# Spot's five body cameras (640x480 greyscale fisheye), camera id = index in this list.
#   calibration: required by the apriltag detector: a ROS camera_info YAML, or a rig file whose
#     camera of the same name is used. Here the rig calib/spot-rig.yaml: the intrinsics of
#     calib/spot/<name>.yaml with the full 3D extrinsics (height, pitch), which the detector
#     needs; `mount` is their planar part.
#   rate_hz: expected frame rate, Hz (default 5). mount: base_link x_m forward, y_m left,
#   yaw_rad of the optical axis (required); the front pair is cross-eyed: frontleft looks
#   right. hfov_rad: horizontal field of view, rad (default 1.2).
#   image_topic: sensor_msgs/Image (required for ros robots); camera_info_topic:
#   sensor_msgs/CameraInfo (default: `camera_info` next to the image topic).
cameras:
  - {name: frontleft, calibration: ../calib/spot-rig.yaml, rate_hz: 5, mount: {x_m: 0.42, y_m: 0.04, yaw_rad: -0.45}, hfov_rad: 2.2,
     image_topic: /spot/camera/frontleft/image, camera_info_topic: /spot/camera/frontleft/camera_info}
  - {name: frontright, calibration: ../calib/spot-rig.yaml, rate_hz: 5, mount: {x_m: 0.42, y_m: -0.04, yaw_rad: 0.45}, hfov_rad: 2.2,
     image_topic: /spot/camera/frontright/image, camera_info_topic: /spot/camera/frontright/camera_info}
  - {name: left, calibration: ../calib/spot-rig.yaml, rate_hz: 5, mount: {x_m: -0.12, y_m: 0.11, yaw_rad: 1.5708}, hfov_rad: 2.2,
     image_topic: /spot/camera/left/image, camera_info_topic: /spot/camera/left/camera_info}
  - {name: right, calibration: ../calib/spot-rig.yaml, rate_hz: 5, mount: {x_m: -0.12, y_m: -0.11, yaw_rad: -1.5708}, hfov_rad: 2.2,
     image_topic: /spot/camera/right/image, camera_info_topic: /spot/camera/right/camera_info}
  - {name: back, calibration: ../calib/spot-rig.yaml, rate_hz: 5, mount: {x_m: -0.42, y_m: 0.0, yaw_rad: 3.1416}, hfov_rad: 2.2,
     image_topic: /spot/camera/back/image, camera_info_topic: /spot/camera/back/camera_info}

detection:
  kind: apriltag                    # apriltag | oracle (oracle is sim only; default oracle)
  family: tagStandard41h12          # the family of the paper's tags (default tag36h11)
  tag_size_m: 0.072                 # black border edge, m: the 200-229 tags of calib/spot-rig.yaml (default 0.2)
  decimate: 1.0                     # quad decimation; 2 halves the work on the Xavier (default 1)
  threads: 1                        # detector threads per camera: 5 cameras on 8 cores (default 1)
  max_range_m: 2.5                  # detections beyond are dropped, m (the Spot trial: 2.5; default 2.5)
  max_frame_age_s: 0.5              # frames older than this when a detector is free are dropped, s (default 0.5)
  queue_depth: 1                    # frames queued per camera; more are dropped and counted (default 1)

planner:
  kind: brule                       # brule | brule-e | brm-optimistic (default brule; --planner)
  max_components: 128               # BRULE K / BRULE-E samples (default 128)
  seed: 0                           # planner RNG seed (default 0)
  timeout_s: 120                    # planning time limit, s; null = none (default null)
  goal: null                        # {x_m, y_m}; null = the map's scenario goal (default null)
  replan_on_observation: false      # replan when a presence is observed (default false)

model:                              # the robot model of estimator and planner (sim-killian.yaml documents every key)
  preset: spot_reference            # the authors' Spot values until `brule calibrate` fits this robot's

estimation:
  masked_ids: []                    # tag ids the estimator ignores (default [])
  gate_chi2_2dof: 13.82              # innovation gate, chi-square 2 dof (null = none, as the reference; default 13.82)

execution:
  follower: turn_then_drive         # turn_then_drive (the reference's) | regulated_pure_pursuit (default turn_then_drive)
  control_rate_hz: 20               # control rate, Hz (default 20)
  command_timeout_s: 0.6            # our commands expire after this, s (spot_ros2 holds each cmd_vel 0.125 s; default 0.6)
  node_tolerance_m: 0.3             # intermediate node reached within, m (reference 0.3; default 0.3)
  turn_then_drive:
    turn_tolerance_rad: 0.15        # stop turning in place within, rad (reference 0.15; default 0.15)
    re_turn_angle_rad: 0.6          # turn in place again above, rad (default 0.6)
    drive_speed_mps: 0.25           # walking speed, m/s (reference 0.25; default 0.25)
    target_clip_m: 1.0              # drive target clipped ahead, m (reference 1; default 1)
    turn_gain_per_s: 1.5            # in-place yaw rate per rad of error, 1/s (default 1.5)
    max_turn_radps: 0.8             # fastest in-place turn, rad/s (default 0.8)
    steer_gain_per_s: 1.0           # yaw rate per rad of error while walking, 1/s (default 1)
    approach_distance_m: 0.0        # slow down within, m; 0 = as the reference (default 0)
  goal:
    goal_tolerance_m: 0.3           # arrived within, m (reference 0.3; default 0.3)
    goal_exit_tolerance_m: 0.45     # not arrived again until beyond, m (default 0.45)
    settle_time_s: 0.5              # stay arrived this long, s (default 0.5)
  progress:
    required_movement_radius_m: 0.5 # progress = moving this far, m (default 0.5)
    required_rotation_rad: 0.5      # ... or turning this much, rad (default 0.5)
    movement_time_allowance_s: 15.0 # ... within this time, else abort, s (default 10)
  limits:                           # Spot walks up to 1.6 m/s and turns up to ~1 rad/s; a trial
                                    # among people stays well below
    max_linear_mps: 0.5             # forward, m/s (default 0.5)
    max_reverse_mps: 0.0            # reverse, m/s: never walk backwards blind (default 0)
    max_angular_radps: 0.8          # yaw rate, rad/s (default 1)
    max_linear_accel_mps2: 0.5      # m/s^2 (default 0.5)
    max_angular_accel_radps2: 1.0   # rad/s^2 (default 2)
  watchdog:
    max_odometry_age_s: 0.5         # odometry older than this holds the robot, s (default 0.5)
    max_camera_age_s: 1.0           # a camera silent this long holds it, s; null = not watched (default 1)
    max_estimate_age_s: 0.5         # s (default 0.5)
    max_future_s: 0.1               # stamps this far ahead tolerated (robot/Xavier clock skew), s (default 0.05)
    abort_after_s: 10.0             # abort when held this long, s; null = hold forever (default 10)

ros:
  domain_id: null                   # DDS domain; null = ROS_DOMAIN_ID, else 0 (default null)
  # distro: jazzy                   # peers' wire format: jazzy (Iron and newer) | humble (build
                                    # with --no-default-features --features humble); must match
                                    # the build, so left out here (default: the build's)
  networks: [127.0.0.1]             # IPv4 interfaces DDS may use; add the Xavier's LAN address on
                                    # the robot (default [127.0.0.1]: nothing leaves the machine)
  namespace: /                      # node namespace, absolute (default /)
  node_name: brule                  # node name (default brule)
  odom_topic: /spot/odometry        # nav_msgs/Odometry, odom -> body (default /odom)
  odom_frame: odom                  # frame_id of the odometry (spot_ros2 may prefix it: spot/odom) (default odom)
  base_frame: body                  # child_frame_id of the odometry: Spot's body frame (default base_link)
  map_frame: map                    # frame of the estimate and the plan (default map)
  cmd_vel_topic: /spot/cmd_vel      # velocity commands (default /cmd_vel)
  cmd_vel_kind: twist               # twist | twist_stamped (spot_ros2 takes Twist; default twist)
  estimate_topic: /brule/estimate   # geometry_msgs/PoseWithCovarianceStamped (default /brule/estimate)
  plan_topic: /brule/plan           # nav_msgs/Path, transient-local (default /brule/plan)
  detections_topic: /brule/tag_detections  # brule_msgs/TagDetection (default /brule/tag_detections)
  diagnostics_topic: /diagnostics   # diagnostic_msgs/DiagnosticArray (default /diagnostics)
  publish_tf: true                  # publish TF map -> odom (only one node may; default true)
  tf_topic: /tf                     # tf2_msgs/TFMessage (default /tf)
  max_image_bytes: 1048576          # larger images are refused and counted: 640x480 mono8 is 307200 B (default 8 MiB)
  sensor_reliability: best_effort   # best_effort (matches any publisher) | reliable (default best_effort)
  sensor_queue_depth: 2             # keep-last depth of every subscription (default 2)

run:
  realtime: true                    # a ROS robot is always real time (default true)
  seed: 0                           # unused on a real robot (default 0)
  log: null                         # MCAP run log path (default null; --log)
  progress_interval_s: 5            # progress line interval, s (default 5)
  log_images: false                 # also log raw camera frames (large; default false)
