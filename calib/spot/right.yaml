# Spot `right` body camera: 640x480 greyscale fisheye, equidistant model. Plausible values
# (not from a real robot): replace them with your robot's calibration.
image_width: 640
image_height: 480
camera_name: right
camera_matrix:
  rows: 3
  cols: 3
  data: [332.0, 0.0, 317.9, 0.0, 331.7, 240.3, 0.0, 0.0, 1.0]
distortion_model: equidistant
distortion_coefficients:
  rows: 1
  cols: 4
  data: [-0.0195, 0.003, -0.0011, 0.0002]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [332.0, 0.0, 317.9, 0.0, 0.0, 331.7, 240.3, 0.0, 0.0, 0.0, 1.0, 0.0]
