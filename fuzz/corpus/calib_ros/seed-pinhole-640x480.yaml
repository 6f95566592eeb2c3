# A 640x480 pinhole camera with plumb_bob (radial-tangential) distortion, in the ROS
# camera_calibration_parsers format (what `camera_calibration` writes and camera_info carries).
# K and D apply to the raw image; R and P are those of a monocular camera (R = I, P = [K | 0]).
image_width: 640
image_height: 480
camera_name: pinhole_640x480
camera_matrix:
  rows: 3
  cols: 3
  data: [525.0, 0.0, 319.5, 0.0, 525.0, 239.5, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.12, 0.05, 0.0005, -0.0003, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [525.0, 0.0, 319.5, 0.0, 0.0, 525.0, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0]
