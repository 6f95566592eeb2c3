# A 1280x720 pinhole camera (about 70 degrees horizontal field of view) with the 8-coefficient
# rational_polynomial model (k1, k2, p1, p2, k3, k4, k5, k6), ROS camera_calibration format.
image_width: 1280
image_height: 720
camera_name: pinhole_1280x720
camera_matrix:
  rows: 3
  cols: 3
  data: [910.0, 0.0, 639.5, 0.0, 910.0, 359.5, 0.0, 0.0, 1.0]
distortion_model: rational_polynomial
distortion_coefficients:
  rows: 1
  cols: 8
  data: [0.28, -0.04, 0.0004, 0.0002, 0.008, 0.62, -0.01, 0.015]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [910.0, 0.0, 639.5, 0.0, 0.0, 910.0, 359.5, 0.0, 0.0, 0.0, 1.0, 0.0]
