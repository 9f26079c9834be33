# A warehouse given as a ROS map_server occupancy grid (maps/warehouse.yaml + .pgm, 0.1 m/px):
# two columns of shelves, a partition wall with a 1.2 m door; unknown cells count as obstacles.
# The robot starts in the lower-left corner and must pass the door to the loading bay on the right.
name: ros_warehouse
map:
  ros_map: maps/warehouse.yaml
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
  - {name: aisle1, x: 9.0, y: 3.4}
  - {name: aisle2, x: 9.0, y: 6.4}
  - {name: corner, x: 1.0, y: 9.4}
  - {name: bay, x: 17.5, y: 6.0}
belief:
  mu0: [0.0, 0.5, 0.0]
  sigma0: [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.002]]
goal: [17.8, 3.0, 0.0]
planning:
  poses: 60
  delta: 1.0
  dfactor: 1
  horizon: 40
  seed: 1
  sampler:
    step: 1.5
    connect_radius: 3.5
