# The short site of the Spot driver tests (tests/spot_hil.rs, tests/fastdds_interop.rs).
name: spot-hil-site
description: "a corridor of 2.6 m with tags on both sides"
landmarks:
  - {id: 10, x_m: 1.0, y_m: 0.9}
  - {id: 11, x_m: 1.6, y_m: -0.9}
  - {id: 12, x_m: 3.6, y_m: 0.2}
roadmap:
  nodes:
    - {x_m: 0.8, y_m: 0.0}
    - {x_m: 1.8, y_m: 0.0}
  edges:
    - [0, 1]
lepd:
  groups: []
scenario:
  start: {x_m: 0.0, y_m: 0.0}
  start_heading_rad: 0.0
  goal: {x_m: 2.6, y_m: 0.0}
  max_sensor_range_m: 2.5
  connection_radius_m: 1.0
