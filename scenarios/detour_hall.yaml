# An eta-binding detour: a 16 x 8 m hall split by a block into two lanes.  The short lane (south,
# 14 m) sees no landmark: its goal trace is about 0.7.  The long lane (north, about 21 m) passes
# two landmarks, and a third one (north_e) hangs at the top of the east passage, where a spur from
# the short lane also sees it (about 19.7 m).  Both informative routes end at about 0.2-0.3
# (m = 40-200).  eta = 0.40 lies between, so the robot must trade distance for information.
#
#    8 +--------------------------------------+
#      |      north_w           north_c       |
#      |                               north_e|
#  5.5 |   +------------------------------+   |
#      |   |            block             |   |
#  2.5 |   +------------------------------+   |
#      | s                                  g |
#    0 +--------------------------------------+
#      0  3                              13  16
name: detour_hall
map:
  boundary: [[0, 0], [16, 0], [16, 8], [0, 8]]
  obstacles:
    - {name: block, polygon: [[3, 2.5], [13, 2.5], [13, 5.5], [3, 5.5]]}
robot:
  radius: 0.2
  speed: 0.5
  noise: {trans: 0.004, drift: 0.0003, turn: 0.002}
sensor: {range: 3.0, fov_deg: 270, range_std: 0.05, bearing_std_deg: 2.0}
landmarks:
  - {name: north_w, x: 4.5, y: 7.7}
  - {name: north_c, x: 9.5, y: 7.7}
  - {name: north_e, x: 15.2, y: 6.5}
belief:
  mu0: [1.0, 1.25, 0.0]
  sigma0: [[0.0025, 0, 0], [0, 0.0025, 0], [0, 0, 0.0003]]
goal: [15.0, 1.25, 0.0]
planning:
  poses: 40
  delta: 1.0
  dfactor: 1
  horizon: 40
  eta: 0.40
  seed: 1
  sampler: {step: 1.5, connect_radius: 3.0}
