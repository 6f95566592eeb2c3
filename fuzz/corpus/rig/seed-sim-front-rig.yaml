# brule camera rig for the simulated robot: one forward pinhole camera (640x480, plumb_bob),
# 0.45 m above the ground and 0.2 m ahead of base_link, level; every tag 0.16 m.
# Same schema as spot-rig.yaml (see the comments there).
cameras:
  - name: front
    calibration: cam.yaml
    mount: { xyz_m: [0.2, 0.0, 0.45], rpy_rad: [0.0, 0.0, 0.0] }
tags:
  default_size_m: 0.16
noise:
  corner_noise_std_px: 0.5
  range_floor_std_m: 0.02
  range_scale_std: 0.01
  bearing_floor_std_rad: 0.005
