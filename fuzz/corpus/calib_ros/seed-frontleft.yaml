# Spot `frontleft` body camera: 640x480 greyscale fisheye, equidistant model. Plausible values
# (not from a real robot): replace them with your robot's calibration.
image_width: 640
image_height: 480
camera_name: frontleft
camera_matrix:
  rows: 3
  cols: 3
  data: [331.2, 0.0, 322.1, 0.0, 330.8, 238.4, 0.0, 0.0, 1.0]
distortion_model: equidistant
distortion_coefficients:
  rows: 1
  cols: 4
  data: [-0.0192, 0.0031, -0.0011, 0.0002]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [331.2, 0.0, 322.1, 0.0, 0.0, 330.8, 238.4, 0.0, 0.0, 0.0, 1.0, 0.0]
