# The paper's Gazebo corridor (Fig. 3): an 18 m corridor, 4 m wide, split in two lanes by two
# inner walls, four cube landmarks 1-4, the turtlebot at s facing the goal g at the other end.
# Table I settings: Delta 0.5, 1, 2, 3 with dFactor 1 and 2 (the robot covers Delta*dFactor
# metres per Delta of planning time), m = 40 poses, horizon T = 20.
name: corridor
map:
  boundary: [[0, 0], [18, 0], [18, 4], [0, 4]]
  obstacles:
    - name: wall1
      polygon: [[4, 1.9], [8, 1.9], [8, 2.1], [4, 2.1]]
    - name: wall2
      polygon: [[10, 1.9], [14, 1.9], [14, 2.1], [10, 2.1]]
robot:
  radius: 0.2          # turtlebot
  speed: 0.5           # m/s, to report execution time
  noise:
    trans: 0.01        # variance of delta_trans per metre [m^2/m]
    drift: 0.004       # variance of heading per metre [rad^2/m]
    turn: 0.01         # variance per squared radian turned
sensor:
  range: 2.5
  fov_deg: 270
  range_std: 0.1
  bearing_std_deg: 3.0
landmarks:
  - {name: lm1, x: 3.0, y: 3.6}
  - {name: lm2, x: 7.0, y: 0.4}
  - {name: lm3, x: 11.0, y: 3.6}
  - {name: lm4, x: 15.0, y: 0.4}
belief:
  mu0: [0.8, 2.0, 0.0]
  sigma0: [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.002]]
goal: [17.2, 2.0, 0.0]
planning:
  poses: 40
  delta: 1.0
  dfactor: 1
  horizon: 20
  seed: 1
