# An eta-binding detour that is also safe at k = 3: an 18 x 12 m hall whose block leaves 4.5 m
# lanes and passages, wide enough for the 3-sigma ellipses of dead reckoning (the detour hall's
# 2.5 m lanes are not: no route of detour_hall meets the collision chance constraint).
# The short lane (south, 13.5 m) sees no landmark: its goal trace is about 0.28.  A spur up the
# east passage sees `east` (about 16.5 m, trace about 0.09); the north loop passes three more
# landmarks (about 29 m, trace about 0.08).  eta = 0.20 lies between the short lane and the
# spur, so the robot must trade distance for information (m = 40, seed 1; measured with
# `tmpgen solve detour_lanes --planner exact --pareto` at eta 5).
#
#   12 +-------------------------------------+
#      |       north_w   north_c   north_e   |
#    8 |        +-------------------+        |
#      |        |       block       |    east|
#  4.5 |        +-------------------+        |
#      |    s                           g    |
#    0 +-------------------------------------+
#      0       4.5                 13.5      18
name: detour_lanes
map:
  boundary: [[0, 0], [18, 0], [18, 12], [0, 12]]
  obstacles:
    - {name: block, polygon: [[4.5, 4.5], [13.5, 4.5], [13.5, 8], [4.5, 8]]}
robot:
  radius: 0.2
  speed: 0.5
  noise: {trans: 0.004, drift: 0.0001, turn: 0.002}
sensor: {range: 3.0, fov_deg: 270, range_std: 0.05, bearing_std_deg: 2.0}
landmarks:
  - {name: north_w, x: 6.0, y: 11.7}
  - {name: north_c, x: 9.0, y: 11.7}
  - {name: north_e, x: 12.0, y: 11.7}
  - {name: east, x: 17.7, y: 6.25}
belief:
  mu0: [2.25, 2.25, 0.0]
  sigma0: [[0.0025, 0, 0], [0, 0.0025, 0], [0, 0, 0.0003]]
goal: [15.75, 2.25, 0.0]
planning:
  poses: 40
  delta: 1.0
  dfactor: 1
  horizon: 40
  eta: 0.20
  seed: 1
  sampler: {step: 2.0, connect_radius: 4.0, clearance: 0.9}
