# Two rooms joined by a 1 m door (tests/test_precheck.py): the robot starts in the west room and
# must reach the east one; a landmark beside the door shrinks the belief before the passage, where
# a 3-sigma ellipse of the start's belief does not fit (door clearance 0.3 m for radius 0.2).
name: door
map:
  boundary: [[0, 0], [8, 0], [8, 4], [0, 4]]
  obstacles:
    - {name: wall_s, polygon: [[3.9, 0], [4.1, 0], [4.1, 1.5], [3.9, 1.5]]}
    - {name: wall_n, polygon: [[3.9, 2.5], [4.1, 2.5], [4.1, 4], [3.9, 4]]}
robot:
  radius: 0.2
  speed: 0.5
  noise: {trans: 0.004, drift: 0.0015, turn: 0.01}
sensor: {range: 2.5, fov_deg: 270, range_std: 0.05, bearing_std_deg: 2.0}
landmarks:
  - {name: post, x: 3.0, y: 3.2}
belief:
  mu0: [1.0, 2.0, 0.0]
  sigma0: [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.002]]
goal: [7.0, 2.0, 0.0]
planning:
  poses: 12
  delta: 1.0
  dfactor: 1.0
  horizon: 40
  seed: 0
  sampler: {step: 1.0, connect_radius: 2.5}
safety: {k_sigma: 3}
