# Mutex stress scenario (brule-reference.md section 9, "stress"; issue 2 item 8).
#
# The robot starts at (0, 0) and must reach (6, 0). Three roadmap nodes lie on the line x = 3:
# node 0 at (3, 3), node 1 at (3, 0), node 2 at (3, -3). Landmark 0 at (3, 4) is seen only near
# node 0 and landmark 1 at (3, -4) only near node 2 (sensor range 3 m). EXACTLY ONE of the two is
# present, each with probability 1/2. A planner that reasons about the correlation visits both
# landmark nodes (S -> 0 -> 1 -> 2 -> G or the mirror): whichever landmark exists, it is seen.
# BRULE-E samples worlds that each hold one landmark, so each of its candidate plans visits only
# one landmark node, and half of the worlds give it no landmark at all.
#
# ---------------------------------------------------------------------------------------------
# MAP FILE FORMAT (this file documents every key; the other maps follow the same schema).
# Frame: the map/world frame (REP-103/105: x east/forward, y north/left, z up), metres, radians.
# Unknown keys are errors. Validation errors name the file and the field.
#
# name:         string, required. Short name used in reports and pictures.
# description:  string, default "". Free text.
#
# landmarks:    list, required (may be []). The mapped AprilTags. Their order in this list is
#               their landmark index (0, 1, ...), which the planner and logs use.
#   - id:             unsigned integer, required, unique. AprilTag id.
#     x_m, y_m:       float, metres, required. Tag position in the map frame.
#     position_std_m: float >= 0, metres, default: none (position exact). Standard deviation
#                     of the mapped position (same in x and y); the estimator may use it.
#
# roadmap:      required; EITHER `nodes` + `edges` OR `grid`.
#   nodes:      list of {x_m, y_m} (metres). Node index = position in the list.
#   edges:      list of [a, b] pairs of node indices; undirected; duplicates merged.
#               Self-loops, unknown indices and a disconnected roadmap are errors.
#   grid:       a generated grid: node index = iy * nx + ix, node (ix, iy) at
#               origin + spacing_m * (ix, iy).
#     origin:     {x_m, y_m}, metres, required. The lower-left node.
#     spacing_m:  float > 0, metres, required.
#     nx, ny:     integers >= 1, required. Nodes along x and y.
#     diagonals:  bool, default false. Also join diagonal neighbours (8-connected).
#
# lepd:         the landmark evanescence probability distribution, default: no groups.
#   groups:     list of independent groups; a landmark may be in at most one group.
#               LANDMARKS IN NO GROUP ARE ALWAYS PRESENT.
#     - kind:     one of independent | latent | mutex | table, required.
#       members:  list of landmark ids (at least one), required.
#       # kind: independent -- each member present independently. Give exactly one of:
#       p_present:       probability in [0, 1], the same for every member;
#       p_present_each:  list of probabilities, one per member, in `members` order.
#       # kind: latent -- with probability p_no_landmarks NO member is present; otherwise each
#       # member is present independently with p_present_given_any. (The paper's "p_z" and the
#       # reference code's p_present use opposite senses; these names say what they mean.)
#       p_no_landmarks:       probability in [0, 1], required.
#       p_present_given_any:  probability in [0, 1], required.
#       # kind: mutex -- exactly one member is present, each with probability 1/len(members).
#       # kind: table -- explicit probabilities of presence patterns; unlisted patterns have
#       # probability 0; the probabilities must sum to 1 (within 1e-9); patterns are unique.
#       rows:
#         - present:      list of member ids present in this pattern (the others absent).
#           probability:  probability in [0, 1].
#
# scenario:     defaults for `brule plan` and the simulator; command-line options override them.
#   start:               {x_m, y_m}, metres, default: none (must then be given on the command line).
#   start_heading_rad:   float, radians, CCW from +x, default 0.
#   goal:                {x_m, y_m}, metres, default: none.
#   max_sensor_range_m:  float > 0, metres, default: the planner's models (5 m).
#                        Landmarks are detected up to this range.
#   connection_radius_m: float > 0, metres, default: the planner's default. Start and goal are
#                        joined to every roadmap node strictly closer than this (never to each other).
# ---------------------------------------------------------------------------------------------

name: mutex-stress
description: "Start (0,0), goal (6,0); nodes (3,3), (3,0), (3,-3); tags at (3,4) and (3,-4), exactly one present."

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
    - kind: mutex
      members: [0, 1]

scenario:
  start: {x_m: 0.0, y_m: 0.0}
  start_heading_rad: 0.0
  goal: {x_m: 6.0, y_m: 0.0}
  max_sensor_range_m: 3.0
  connection_radius_m: 5.0   # > 4.24 m, so start and goal reach all three nodes
