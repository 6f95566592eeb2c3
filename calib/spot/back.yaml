# Spot `back` body camera: 640x480 greyscale fisheye, equidistant model. Plausible values
# (not from a real robot): replace them with your robot's calibration.
image_width: 640
image_height: 480
camera_name: back
camera_matrix:
  rows: 3
  cols: 3
  data: [330.7, 0.0, 321.5, 0.0, 330.2, 239.8, 0.0, 0.0, 1.0]
distortion_model: equidistant
distortion_coefficients:
  rows: 1
  cols: 4
  data: [-0.0189, 0.0032, -0.001, 0.0002]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [330.7, 0.0, 321.5, 0.0, 0.0, 330.2, 239.8, 0.0, 0.0, 0.0, 1.0, 0.0]
