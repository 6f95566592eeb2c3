# Killian Court replica: the paper's real-world trial (brule-reference.md section 10), rebuilt
# for the simulated robot (issues 5/6). The paper's roadmap had 16 nodes (0..15) plus the start
# (16) and goal (17); its plans were
#   BRULE-E: [16 (start), 0, 5, 6, 10, 15, 17 (goal)]
#   BRULE:   [16, 0, 1, 6, 9, 14, 15, 17]
# and the two mutually exclusive landmarks ("landmark 6" and "landmark 9", probably tags 206
# and 209) stood near nodes 6 and 9. The original coordinates are not published; this layout is
# ours: a 4 x 4 lattice, 5 m apart, 8-connected, so that both plans above are paths in it.
#
#   y = 15 m  12 -- 13 -- 14 -- 15    goal (16, 16) joins node 15 only
#   y = 10 m   8 --  9 -- 10 -- 11    tag 209 at (4.5, 10.5), 0.7 m from node 9
#   y = 5 m    4 --  5 --  6 --  7    tag 206 at (10.5, 4.5), 0.7 m from node 6
#   y = 0 m    0 --  1 --  2 --  3    start (-1, -1) joins node 0 only
#             x=0   x=5   x=10  x=15  (plus both diagonals in every cell)
#
# Always-present tags 200-202 around the start let the robot localise before it sets off. The
# sensor range is 2.5 m and the start/goal connection radius 2 m, as on Spot. With the planner's
# default models and metric, BRULE's plan visits both mutex nodes (6 and 9) and BRULE-E's only
# one (`brule plan --map maps/killian.yaml --planner brule|brule-e`); with 3 m spacing the
# landmarks matter too little for either to detour.
#
# The map format is documented key by key in maps/mutex-stress.yaml.

name: killian
description: "Replica of the paper's Killian Court trial: 16-node lattice, mutex tags 206/209 near nodes 6 and 9."

landmarks:
  - {id: 200, x_m: 0.5, y_m: -1.5}    # always present, near the start
  - {id: 201, x_m: -1.5, y_m: 0.5}    # always present, near the start
  - {id: 202, x_m: 1.5, y_m: 1.0}     # always present, between start and node 1
  - {id: 206, x_m: 10.5, y_m: 4.5}    # mutex with 209, 0.71 m from node 6
  - {id: 209, x_m: 4.5, y_m: 10.5}    # mutex with 206, 0.71 m from node 9

roadmap:
  nodes:
    - {x_m: 0.0, y_m: 0.0}    # node 0, start side
    - {x_m: 5.0, y_m: 0.0}    # node 1
    - {x_m: 10.0, y_m: 0.0}    # node 2
    - {x_m: 15.0, y_m: 0.0}    # node 3
    - {x_m: 0.0, y_m: 5.0}    # node 4
    - {x_m: 5.0, y_m: 5.0}    # node 5
    - {x_m: 10.0, y_m: 5.0}    # node 6, near mutex tag 206
    - {x_m: 15.0, y_m: 5.0}    # node 7
    - {x_m: 0.0, y_m: 10.0}    # node 8
    - {x_m: 5.0, y_m: 10.0}    # node 9, near mutex tag 209
    - {x_m: 10.0, y_m: 10.0}    # node 10
    - {x_m: 15.0, y_m: 10.0}    # node 11
    - {x_m: 0.0, y_m: 15.0}    # node 12
    - {x_m: 5.0, y_m: 15.0}    # node 13
    - {x_m: 10.0, y_m: 15.0}    # node 14
    - {x_m: 15.0, y_m: 15.0}    # node 15, goal side
  edges:
    - [0, 1]
    - [0, 4]
    - [0, 5]
    - [1, 4]
    - [1, 2]
    - [1, 5]
    - [1, 6]
    - [2, 5]
    - [2, 3]
    - [2, 6]
    - [2, 7]
    - [3, 6]
    - [3, 7]
    - [4, 5]
    - [4, 8]
    - [4, 9]
    - [5, 8]
    - [5, 6]
    - [5, 9]
    - [5, 10]
    - [6, 9]
    - [6, 7]
    - [6, 10]
    - [6, 11]
    - [7, 10]
    - [7, 11]
    - [8, 9]
    - [8, 12]
    - [8, 13]
    - [9, 12]
    - [9, 10]
    - [9, 13]
    - [9, 14]
    - [10, 13]
    - [10, 11]
    - [10, 14]
    - [10, 15]
    - [11, 14]
    - [11, 15]
    - [12, 13]
    - [13, 14]
    - [14, 15]

lepd:
  groups:
    - kind: mutex        # exactly one of the two tags is on the wall in any run
      members: [206, 209]

scenario:
  start: {x_m: -1.0, y_m: -1.0}   # the paper's node 16
  start_heading_rad: 0.0
  goal: {x_m: 16.0, y_m: 16.0}    # the paper's node 17
  max_sensor_range_m: 2.5
  connection_radius_m: 2.0
