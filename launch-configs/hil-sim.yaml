# hil-sim: the simulator side of a hardware-in-the-loop run. The simulated Spot of
# sim-killian-apriltag.yaml (killian map, sampled presence, noisy base, drifting odometry, five
# rendered fisheye cameras through calib/spot-rig.yaml) as a ROS 2 node that stands in for the
# spot_ros2 driver: it publishes what hil-robot.yaml (and spot-xavier.yaml) subscribe to and
# obeys the cmd_vel they publish.
#
#   brule simulate launch-configs/hil-sim.yaml [--seed N] [--actuation-lag-s S]
#   brule run launch-configs/hil-robot.yaml            # the robot side (another terminal or machine)
#   brule trial launch-configs/hil-sim.yaml --hil launch-configs/hil-robot.yaml   # a whole trial
#
# Out: per camera sensor_msgs/Image (mono8) on image_topic and sensor_msgs/CameraInfo on
# camera_info_topic (default: `camera_info` next to the image topic), nav_msgs/Odometry on
# ros.odom_topic (ros.odom_frame -> ros.base_frame), the true pose as geometry_msgs/PoseStamped
# on /brule/ground_truth (ros.map_frame; for the analysis only). In: ros.cmd_vel_topic
# (ros.cmd_vel_kind: twist | twist_stamped), acting after sim.physics.actuation_lag_s
# (--actuation-lag-s overrides it), clamped to
# execution.limits (the simulated base's own limits) and expiring after
# execution.command_timeout_s (a silent robot side stops the base). Wall-clock time.
# Stops on Ctrl-C, SIGTERM or sim.physics.max_duration_s and prints the true final pose and
# goal error. Two machines: the same ROS_DOMAIN_ID on both, each machine's LAN address in its
# config's ros.networks. Keys as in sim-killian.yaml; the robot-side keys (planner,
# estimation, the rest of execution) are not used here.

name: hil-sim
map: ../maps/killian.yaml

robot:
  kind: sim                         # the simulated robot (required)
  start: null                       # the true start, map frame; null = the map's scenario start

# Rendering is in the physics loop: at 4 Hz x 5 cameras a loaded 2-core machine fell behind the
# wall clock (stale stamps: the robot's watchdog held it, as it should); at 2 Hz it kept up.
cameras:                            # must match hil-robot.yaml: names, calibrations, topics, rates
  - {name: frontleft, calibration: ../calib/spot-rig.yaml, rate_hz: 2, mount: {x_m: 0.42, y_m: 0.04, yaw_rad: -0.45}, hfov_rad: 1.9,
     image_topic: /spot/camera/frontleft/image, camera_info_topic: /spot/camera/frontleft/camera_info}
  - {name: frontright, calibration: ../calib/spot-rig.yaml, rate_hz: 2, mount: {x_m: 0.42, y_m: -0.04, yaw_rad: 0.45}, hfov_rad: 1.9,
     image_topic: /spot/camera/frontright/image, camera_info_topic: /spot/camera/frontright/camera_info}
  - {name: left, calibration: ../calib/spot-rig.yaml, rate_hz: 2, mount: {x_m: -0.12, y_m: 0.11, yaw_rad: 1.5708}, hfov_rad: 1.9,
     image_topic: /spot/camera/left/image, camera_info_topic: /spot/camera/left/camera_info}
  - {name: right, calibration: ../calib/spot-rig.yaml, rate_hz: 2, mount: {x_m: -0.12, y_m: -0.11, yaw_rad: -1.5708}, hfov_rad: 1.9,
     image_topic: /spot/camera/right/image, camera_info_topic: /spot/camera/right/camera_info}
  - {name: back, calibration: ../calib/spot-rig.yaml, rate_hz: 2, mount: {x_m: -0.42, y_m: 0.0, yaw_rad: 3.1416}, hfov_rad: 1.9,
     image_topic: /spot/camera/back/image, camera_info_topic: /spot/camera/back/camera_info}

detection:
  kind: apriltag                    # the simulator renders images (required here)
  family: tag36h11                  # family of the rendered tags (hil-robot.yaml says the same)
  tag_size_m: 0.2                   # rendered tag size, m
  max_range_m: 2.5                  # frames are rendered whatever the range; used by the view cones

execution:
  command_timeout_s: 0.6            # a cmd_vel stops acting after this, s (spot_ros2 behaves alike)
  limits:                           # the simulated base's limits (Spot walks up to 1.6 m/s)
    max_linear_mps: 1.6
    max_reverse_mps: 1.0
    max_angular_radps: 1.5
    max_linear_accel_mps2: 1.0
    max_angular_accel_radps2: 3.0

sim:
  presence: {kind: sample, seed: 0} # which tags are there (--seed draws another world)
  tag_height_m: 0.5
  physics:
    physics_rate_hz: 100
    odometry_rate_hz: 50
    actuation: {linear_scale_std: 0.05, linear_std_mps: 0.01, angular_scale_std: 0.05, angular_std_radps: 0.01}
    odometry:
      along_track_noise_m_per_sqrt_m: 0.02
      cross_track_noise_m_per_sqrt_m: 0.02
      heading_noise_rad_per_sqrt_m: 0.001
      heading_noise_rad_per_sqrt_s: 0.001
    faults: []
    max_duration_s: 3600            # the simulator stops after this long, s
    actuation_lag_s: 0.05           # a cmd_vel acts this long after it arrives, s (0 to 2; default 0)

ros:
  domain_id: null                   # DDS domain; null = ROS_DOMAIN_ID, else 0
  networks: [127.0.0.1]             # IPv4 interfaces DDS may use; add this machine's LAN address for two machines
  node_name: brule_sim              # node name (the robot side is `brule`)
  odom_topic: /spot/odometry        # nav_msgs/Odometry published here
  odom_frame: odom                  # its frame_id
  base_frame: body                  # its child_frame_id (Spot's body frame)
  map_frame: map                    # frame of /brule/ground_truth
  cmd_vel_topic: /spot/cmd_vel      # velocity commands obeyed
  cmd_vel_kind: twist               # twist | twist_stamped
  sensor_queue_depth: 2             # keep-last depth of the sensor publishers

run:
  seed: 0                           # noise seed (--seed)
