# An office floor, 20 m x 15 m: a hallway (y 6.1-8.9) between three rooms below (A, B, C) and
# two rooms above (D, E); 20 cm walls, 1 m doors.  The robot starts in room A (lower left) and
# must reach room E (upper right); six landmarks are spread over the rooms and the hallway.
#
#   15 +---------------------+---------------------+
#      |  D   [desk]         |          E  [shelf] |
#      |                     |                 g   |
#    9 +-----+ +-------------+---------+ +---------+
#      |             hallway                       |
#    6 +---+ +-------------+ +---------+ +---+ +---+
#      |  A                |    B      |     C     |
#      | s                 |           |           |
#    0 +-------------------+-----------+-----------+
#      0                   7           14          20
name: office
map:
  boundary: [[0, 0], [20, 0], [20, 15], [0, 15]]
  obstacles:
    # hallway, south wall (doors to A at x 2.5-3.5, to B at 10-11, to C at 16.5-17.5)
    - {name: south1, polygon: [[0, 5.9], [2.5, 5.9], [2.5, 6.1], [0, 6.1]]}
    - {name: south2, polygon: [[3.5, 5.9], [10, 5.9], [10, 6.1], [3.5, 6.1]]}
    - {name: south3, polygon: [[11, 5.9], [16.5, 5.9], [16.5, 6.1], [11, 6.1]]}
    - {name: south4, polygon: [[17.5, 5.9], [20, 5.9], [20, 6.1], [17.5, 6.1]]}
    # hallway, north wall (doors to D at x 4-5, to E at 14-15)
    - {name: north1, polygon: [[0, 8.9], [4, 8.9], [4, 9.1], [0, 9.1]]}
    - {name: north2, polygon: [[5, 8.9], [14, 8.9], [14, 9.1], [5, 9.1]]}
    - {name: north3, polygon: [[15, 8.9], [20, 8.9], [20, 9.1], [15, 9.1]]}
    # walls between the rooms
    - {name: wall_ab, polygon: [[6.9, 0], [7.1, 0], [7.1, 5.9], [6.9, 5.9]]}
    - {name: wall_bc, polygon: [[13.9, 0], [14.1, 0], [14.1, 5.9], [13.9, 5.9]]}
    - {name: wall_de, polygon: [[9.9, 9.1], [10.1, 9.1], [10.1, 15], [9.9, 15]]}
    # furniture
    - {name: desk, polygon: [[2, 11.5], [3.5, 11.5], [3.5, 12.5], [2, 12.5]]}
    - {name: shelf, polygon: [[16, 13.2], [18, 13.2], [18, 14], [16, 14]]}
    - {name: table_b, polygon: [[9.5, 2], [11.5, 2], [11.5, 3.5], [9.5, 3.5]]}
robot:
  radius: 0.2
  speed: 0.5
  noise:
    trans: 0.004
    drift: 0.0015
    turn: 0.01
sensor:
  range: 3.0
  fov_deg: 270
  range_std: 0.05
  bearing_std_deg: 2.0
landmarks:
  - {name: plant, x: 5.5, y: 1.0}          # room A
  - {name: printer, x: 4.0, y: 7.5}        # hallway, west
  - {name: board, x: 12.5, y: 7.5}         # hallway, east
  - {name: cabinet, x: 12.5, y: 4.5}       # room B
  - {name: lamp, x: 8.5, y: 13.5}          # room D
  - {name: poster, x: 12.0, y: 10.5}       # room E
belief:
  mu0: [1.5, 2.0, 0.0]
  sigma0: [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.002]]
goal: [18.0, 11.5, 1.5707963267948966]
planning:
  poses: 60
  delta: 1.0
  dfactor: 1
  horizon: 40
  seed: 1
  sampler:
    step: 1.0
    connect_radius: 3.0
