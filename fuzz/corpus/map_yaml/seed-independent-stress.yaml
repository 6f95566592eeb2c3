# Independent stress scenario: the mutex stress map (maps/mutex-stress.yaml) with the two
# landmarks present independently, p = 0.5 each. A quarter of the worlds have neither landmark,
# a quarter both. Compare what BRULE, BRULE-E and the optimistic BRM choose here with their
# choices on the mutex map (issue 2: report, do not force an answer).
#
# The map format is documented key by key in maps/mutex-stress.yaml.

name: independent-stress
description: "Start (0,0), goal (6,0); nodes (3,3), (3,0), (3,-3); tags at (3,4) and (3,-4), each present independently with p = 0.5."

landmarks:
  - {id: 0, x_m: 3.0, y_m: 4.0}    # index 0, seen from node 0
  - {id: 1, x_m: 3.0, y_m: -4.0}   # index 1, seen from node 2

roadmap:
  nodes:
    - {x_m: 3.0, y_m: 3.0}    # node 0, near landmark 0
    - {x_m: 3.0, y_m: 0.0}    # node 1, on the straight line start -> goal, sees nothing
    - {x_m: 3.0, y_m: -3.0}   # node 2, near landmark 1
  # The two landmark nodes are joined only through node 1, so visiting both costs a detour
  # (0 -> 1 -> 2); start and goal reach every node through the connection radius.
  edges:
    - [0, 1]
    - [1, 2]

lepd:
  groups:
    - kind: independent
      members: [0, 1]
      p_present: 0.5   # each landmark, independently

scenario:
  start: {x_m: 0.0, y_m: 0.0}
  start_heading_rad: 0.0
  goal: {x_m: 6.0, y_m: 0.0}
  max_sensor_range_m: 3.0
  connection_radius_m: 5.0   # > 4.24 m, so start and goal reach all three nodes
