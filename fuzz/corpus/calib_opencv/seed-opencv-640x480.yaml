%YAML:1.0
---
# The same camera as pinhole-640x480.yaml in OpenCV FileStorage YAML (what OpenCV's calibration
# sample writes); brule reads it with OpenCV itself.
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 525., 0., 319.5, 0., 525., 239.5, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.12, 0.05, 0.0005, -0.0003, 0. ]
