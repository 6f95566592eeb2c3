# brule camera rig: Spot's five body cameras, the paper's tag sizes and the measurement noise
# model. Loaded with `brule::perception::load_rig` (and by `brule detect --calib`).
#
# Frames (REP-103): base_link x forward, y left, z up, at ground level under the body centre.
# `mount` is base_link_from_camera_link: camera_link has x along the viewing direction, y left,
# z up; the optical frame (z forward, x right, y down) is derived from it.
# `rpy_rad` = roll, pitch, yaw in radians about fixed x, y, z (URDF `origin rpy`); a positive
# pitch tilts the view down.
# The extrinsics are plausible for Spot (front cameras cross-eyed and tilted down, side and
# back cameras level-ish), not measured: replace them with your robot's TF.
cameras:
  - name: frontleft
    calibration: cv.yaml      # path relative to this file
    frame_id: frontleft_fisheye           # optical frame id of the images (default <name>_optical)
    mount: { xyz_m: [0.42, 0.04, 0.52], rpy_rad: [0.0, 0.35, -0.45] }
  - name: frontright
    calibration: fe.yaml
    frame_id: frontright_fisheye
    mount: { xyz_m: [0.42, -0.04, 0.52], rpy_rad: [0.0, 0.35, 0.45] }
  - name: left
    calibration: fe.yaml
    frame_id: left_fisheye
    mount: { xyz_m: [-0.12, 0.11, 0.50], rpy_rad: [0.0, 0.15, 1.5708] }
  - name: right
    calibration: fe.yaml
    frame_id: right_fisheye
    mount: { xyz_m: [-0.12, -0.11, 0.50], rpy_rad: [0.0, 0.15, -1.5708] }
  - name: back
    calibration: fe.yaml
    frame_id: back_fisheye
    mount: { xyz_m: [-0.42, 0.0, 0.52], rpy_rad: [0.0, 0.15, 3.14159] }

# Tag size = the edge of the black border square, metres (not the paper). A single-id rule
# (`id: N`) wins over a range; ranges must not overlap; ids matching nothing use
# `default_size_m` or, without it, are reported as skipped.
tags:
  sizes:
    - { first_id: 0, last_id: 9, size_m: 0.113 }
    - { first_id: 50, last_id: 89, size_m: 0.09525 }
    - { first_id: 200, last_id: 229, size_m: 0.072 }

# Measurement covariance of (range, bearing), see brule::perception::pose:
#   sigma_range^2   = range_floor_std_m^2 + (range_scale_std * r)^2 + (d^2 * corner_noise_std_px / (f * s))^2
#   sigma_bearing^2 = bearing_floor_std_rad^2 + (corner_noise_std_px / f)^2
# (r flattened range, d camera distance, f focal length in px, s tag size). Both floors must be > 0.
noise:
  corner_noise_std_px: 0.5     # detected corner noise, pixels
  range_floor_std_m: 0.02      # range noise left for a perfect image, metres
  range_scale_std: 0.01        # range noise proportional to range (calibration, tag size), fraction
  bearing_floor_std_rad: 0.005 # bearing noise left for a perfect image (extrinsic yaw), radians
