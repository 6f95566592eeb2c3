# A 640x480 fisheye camera (about 140 degrees horizontal field of view), equidistant
# (Kannala-Brandt / OpenCV fisheye) model with coefficients k1..k4, ROS camera_calibration format.
image_width: 640
image_height: 480
camera_name: fisheye_640x480
camera_matrix:
  rows: 3
  cols: 3
  data: [260.0, 0.0, 319.5, 0.0, 260.0, 239.5, 0.0, 0.0, 1.0]
distortion_model: equidistant
distortion_coefficients:
  rows: 1
  cols: 4
  data: [-0.015, 0.003, -0.0008, 0.0001]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [260.0, 0.0, 319.5, 0.0, 0.0, 260.0, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0]
