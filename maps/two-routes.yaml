# Two routes, one mutex pair: the smallest map where replanning on observed presence changes
# the route. The robot starts at (0, 0) and must reach (20, 0). A north route (nodes 1-2-3) and
# a south route (4-5-6) join at node 0 near the start and node 7 near the goal; they cross only
# at nodes 1-4, so no plan can visit both corridors' middles (a plan never revisits a node).
# Tag 301 is 0.8 m north of node 2, tag 302 0.8 m south of node 5, and EXACTLY ONE of them is
# on the wall. Tags 300 and 303 near the start are always there (the robot localises before
# it sets off); nothing else is seen after the start.
#
#   y = 5      1 ---- 2 (301) ---- 3
#            /  |                    \
#   y = 0  S - 0   |                  7 - G
#            \  |                    /
#   y = -5     4 ---- 5 (302) ---- 6
#             x=6    x=10         x=14
#
# Each route sees one of the two with probability 1/2, so a planner that plans once picks
# one (the north, which is a little shorter) and half the time drives to the goal on odometry
# alone. With `planner.replan_on_observation`, a robot that finds 301 absent knows 302 is there,
# replans, and turns back to the south route (tests/replan.rs, EXPERIMENTS.md).
#
# The map format is documented key by key in maps/mutex-stress.yaml.

name: two-routes
description: "North and south routes, mutex tags 301/302 halfway along each; always-present tags near the start."

landmarks:
  - {id: 300, x_m: 0.5, y_m: 1.5}     # always present, near the start
  - {id: 303, x_m: 0.5, y_m: -1.5}    # always present, near the start
  - {id: 301, x_m: 10.0, y_m: 5.8}    # mutex with 302, 0.8 m north of node 2
  - {id: 302, x_m: 10.0, y_m: -6.0}   # mutex with 301, 0.8 m south of node 5

roadmap:
  nodes:
    - {x_m: 2.0, y_m: 0.0}     # node 0, start side
    - {x_m: 6.0, y_m: 4.0}     # node 1, north
    - {x_m: 10.0, y_m: 5.0}    # node 2, north, near tag 301
    - {x_m: 14.0, y_m: 4.0}    # node 3, north
    - {x_m: 6.0, y_m: -4.2}    # node 4, south
    - {x_m: 10.0, y_m: -5.2}   # node 5, south, near tag 302
    - {x_m: 14.0, y_m: -4.2}   # node 6, south
    - {x_m: 18.0, y_m: 0.0}    # node 7, goal side
  edges:
    - [0, 1]
    - [1, 2]
    - [2, 3]
    - [3, 7]
    - [0, 4]
    - [4, 5]
    - [5, 6]
    - [6, 7]
    - [1, 4]

lepd:
  groups:
    - kind: mutex        # exactly one of the two tags is on the wall in any run
      members: [301, 302]

scenario:
  start: {x_m: 0.0, y_m: 0.0}
  start_heading_rad: 0.0
  goal: {x_m: 20.0, y_m: 0.0}
  max_sensor_range_m: 2.5
  connection_radius_m: 3.0
