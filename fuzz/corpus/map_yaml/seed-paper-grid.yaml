# A paper-sized environment (the paper's simulation experiments, brule-reference.md section 8):
# 100 m x 100 m, an 11 x 11 roadmap grid at x, y in {0, 10, ..., 100}, 8-connected (121 nodes,
# 420 edges), 100 landmarks with a mix of every LEPD kind, sensor range 5 m, start/goal
# connection radius 20 m. Landmark positions were drawn once, uniformly, and rounded to 1 cm.
#
#   ids   0-29   independent, p_present cycling 0.1, 0.25, 0.5, 0.75, 0.9   (diffuse)
#   ids 100-109  latent cluster A in [20,30] x [60,70] m, p_no_landmarks 0.5, p_present_given_any 0.75
#   ids 110-119  latent cluster B in [70,80] x [20,30] m, p_no_landmarks 0.1, p_present_given_any 0.5
#   ids 200-207  mutex class 1 (exactly one present, diffuse)
#   ids 210-217  mutex class 2 (exactly one present, diffuse)
#   ids 300-302  explicit table near the centre
#   ids 400-430  always present (in no group; diffuse)
#
# The map format is documented key by key in maps/mutex-stress.yaml. The planner benchmark
# and `brule plan` use this file; the 66 experiment environments are generated separately
# (`brule experiment generate`).

name: paper-grid
description: "11x11 grid, 10 m spacing, 8-connected; 100 landmarks in independent, latent, mutex and table groups."

landmarks:
  # independent
  - {id: 0, x_m: 68.25, y_m: 28.88}
  - {id: 1, x_m: 14.49, y_m: 64.47}
  - {id: 2, x_m: 62.32, y_m: 72.64}
  - {id: 3, x_m: 73.43, y_m: 32.21}
  - {id: 4, x_m: 23.71, y_m: 24.14}
  - {id: 5, x_m: 31.9, y_m: 93.43}
  - {id: 6, x_m: 28.04, y_m: 73.25}
  - {id: 7, x_m: 13.49, y_m: 63.26}
  - {id: 8, x_m: 4.78, y_m: 1.5}
  - {id: 9, x_m: 83.88, y_m: 73.69}
  - {id: 10, x_m: 73.47, y_m: 50.26}
  - {id: 11, x_m: 93.95, y_m: 55.05}
  - {id: 12, x_m: 42.05, y_m: 0.65}
  - {id: 13, x_m: 6.21, y_m: 84.69}
  - {id: 14, x_m: 61.43, y_m: 36.93}
  - {id: 15, x_m: 60.81, y_m: 30.22}
  - {id: 16, x_m: 78.03, y_m: 60.15}
  - {id: 17, x_m: 32.43, y_m: 23.81}
  - {id: 18, x_m: 44.08, y_m: 77.42}
  - {id: 19, x_m: 52.45, y_m: 78.85}
  - {id: 20, x_m: 55.68, y_m: 51.12}
  - {id: 21, x_m: 24.14, y_m: 86.95}
  - {id: 22, x_m: 9.04, y_m: 87.92}
  - {id: 23, x_m: 46.23, y_m: 14.34}
  - {id: 24, x_m: 40.65, y_m: 93.89}
  - {id: 25, x_m: 45.23, y_m: 62.66}
  - {id: 26, x_m: 29.98, y_m: 56.93}
  - {id: 27, x_m: 3.28, y_m: 21.04}
  - {id: 28, x_m: 45.05, y_m: 96.16}
  - {id: 29, x_m: 60.25, y_m: 36.71}
  # latent cluster A
  - {id: 100, x_m: 24.6, y_m: 64.42}
  - {id: 101, x_m: 22.03, y_m: 60.99}
  - {id: 102, x_m: 23.85, y_m: 68.26}
  - {id: 103, x_m: 24.64, y_m: 62.22}
  - {id: 104, x_m: 23.92, y_m: 69.72}
  - {id: 105, x_m: 29.53, y_m: 60.33}
  - {id: 106, x_m: 26.18, y_m: 63.63}
  - {id: 107, x_m: 26.82, y_m: 60.15}
  - {id: 108, x_m: 23.56, y_m: 67.19}
  - {id: 109, x_m: 24.56, y_m: 69.27}
  # latent cluster B
  - {id: 110, x_m: 70.17, y_m: 26.53}
  - {id: 111, x_m: 71.46, y_m: 23.59}
  - {id: 112, x_m: 79.21, y_m: 24.67}
  - {id: 113, x_m: 70.84, y_m: 26.27}
  - {id: 114, x_m: 78.79, y_m: 22.52}
  - {id: 115, x_m: 79.46, y_m: 29.12}
  - {id: 116, x_m: 78.87, y_m: 24.3}
  - {id: 117, x_m: 71.24, y_m: 21.98}
  - {id: 118, x_m: 73.27, y_m: 29.52}
  - {id: 119, x_m: 73.87, y_m: 28.57}
  # mutex class 1
  - {id: 200, x_m: 24.71, y_m: 15.12}
  - {id: 201, x_m: 39.67, y_m: 67.71}
  - {id: 202, x_m: 70.56, y_m: 33.97}
  - {id: 203, x_m: 16.69, y_m: 68.65}
  - {id: 204, x_m: 94.02, y_m: 67.7}
  - {id: 205, x_m: 97.85, y_m: 88.07}
  - {id: 206, x_m: 68.73, y_m: 77.83}
  - {id: 207, x_m: 86.86, y_m: 7.32}
  # mutex class 2
  - {id: 210, x_m: 71.67, y_m: 38.13}
  - {id: 211, x_m: 22.99, y_m: 11.07}
  - {id: 212, x_m: 0.97, y_m: 15.31}
  - {id: 213, x_m: 13.41, y_m: 90.82}
  - {id: 214, x_m: 69.68, y_m: 60.33}
  - {id: 215, x_m: 3.89, y_m: 12.49}
  - {id: 216, x_m: 16.31, y_m: 69.39}
  - {id: 217, x_m: 72.05, y_m: 57.99}
  # table
  - {id: 300, x_m: 54.34, y_m: 47.09}
  - {id: 301, x_m: 46.88, y_m: 49.45}
  - {id: 302, x_m: 50.27, y_m: 52.96}
  # always present
  - {id: 400, x_m: 81.99, y_m: 51.67}
  - {id: 401, x_m: 46.68, y_m: 79.97}
  - {id: 402, x_m: 85.83, y_m: 39.88}
  - {id: 403, x_m: 7.96, y_m: 77.57}
  - {id: 404, x_m: 70.45, y_m: 32.64}
  - {id: 405, x_m: 57.52, y_m: 50.76}
  - {id: 406, x_m: 70.61, y_m: 82.3}
  - {id: 407, x_m: 55.87, y_m: 77.09}
  - {id: 408, x_m: 11.68, y_m: 51.16}
  - {id: 409, x_m: 93.34, y_m: 15.56}
  - {id: 410, x_m: 41.73, y_m: 30.99}
  - {id: 411, x_m: 52.66, y_m: 44.7}
  - {id: 412, x_m: 28.32, y_m: 23.3}
  - {id: 413, x_m: 51.97, y_m: 32.56}
  - {id: 414, x_m: 19.99, y_m: 1.51}
  - {id: 415, x_m: 69.66, y_m: 18.13}
  - {id: 416, x_m: 82.55, y_m: 73.93}
  - {id: 417, x_m: 67.66, y_m: 26.89}
  - {id: 418, x_m: 34.97, y_m: 52.68}
  - {id: 419, x_m: 53.02, y_m: 80.62}
  - {id: 420, x_m: 3.93, y_m: 68.17}
  - {id: 421, x_m: 72.38, y_m: 12.33}
  - {id: 422, x_m: 70.96, y_m: 68.02}
  - {id: 423, x_m: 56.8, y_m: 13.75}
  - {id: 424, x_m: 38.98, y_m: 70.26}
  - {id: 425, x_m: 95.47, y_m: 87.47}
  - {id: 426, x_m: 82.98, y_m: 94.3}
  - {id: 427, x_m: 89.54, y_m: 71.32}
  - {id: 428, x_m: 79.97, y_m: 88.94}
  - {id: 429, x_m: 26.63, y_m: 84.61}
  - {id: 430, x_m: 81.66, y_m: 70.07}

roadmap:
  grid:
    origin: {x_m: 0.0, y_m: 0.0}
    spacing_m: 10.0
    nx: 11
    ny: 11
    diagonals: true

lepd:
  groups:
    - kind: independent
      members: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29]
      p_present_each: [0.1, 0.25, 0.5, 0.75, 0.9, 0.1, 0.25, 0.5, 0.75, 0.9, 0.1, 0.25, 0.5, 0.75, 0.9, 0.1, 0.25, 0.5, 0.75, 0.9, 0.1, 0.25, 0.5, 0.75, 0.9, 0.1, 0.25, 0.5, 0.75, 0.9]
    - kind: latent
      members: [100, 101, 102, 103, 104, 105, 106, 107, 108, 109]
      p_no_landmarks: 0.5
      p_present_given_any: 0.75
    - kind: latent
      members: [110, 111, 112, 113, 114, 115, 116, 117, 118, 119]
      p_no_landmarks: 0.1
      p_present_given_any: 0.5
    - kind: mutex
      members: [200, 201, 202, 203, 204, 205, 206, 207]
    - kind: mutex
      members: [210, 211, 212, 213, 214, 215, 216, 217]
    - kind: table
      members: [300, 301, 302]
      rows:
        - {present: [], probability: 0.1}
        - {present: [300], probability: 0.2}
        - {present: [301, 302], probability: 0.3}
        - {present: [300, 301, 302], probability: 0.4}

scenario:
  start: {x_m: 3.0, y_m: 4.0}
  goal: {x_m: 96.0, y_m: 91.0}
  max_sensor_range_m: 5.0
  connection_radius_m: 20.0
