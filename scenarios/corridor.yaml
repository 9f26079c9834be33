# The paper's Gazebo corridor (Fig. 3): an 18 m corridor, 5 m wide, split in two lanes by two
# inner walls, four cube landmarks 1-4, the turtlebot at s facing the goal g at the other end.
# Table I settings: Delta 0.5, 1, 2, 3 with dFactor 1 and 2 (the robot covers Delta*dFactor
# metres per Delta of planning time), m = 40 poses, horizon T = 20.
name: corridor
map:
  boundary: [[0, 0], [18, 0], [18, 5], [0, 5]]
  obstacles:
    - name: wall1
      polygon: [[4, 2.4], [8, 2.4], [8, 2.6], [4, 2.6]]
    - name: wall2
      polygon: [[10, 2.4], [14, 2.4], [14, 2.6], [10, 2.6]]
robot:
  radius: 0.2          # turtlebot
  speed: 0.5           # m/s, to report execution time
  noise:
    trans: 0.004       # variance of delta_trans per metre [m^2/m]
    drift: 0.0003      # variance of heading per metre [rad^2/m]
    turn: 0.002        # variance per squared radian turned
sensor:
  range: 3.0
  fov_deg: 270
  range_std: 0.05
  bearing_std_deg: 1.5
landmarks:
  - {name: lm1, x: 3.0, y: 4.6}
  - {name: lm2, x: 7.0, y: 0.4}
  - {name: lm3, x: 11.0, y: 4.6}
  - {name: lm4, x: 15.0, y: 0.4}
belief:
  mu0: [1.5, 2.5, 0.0]
  sigma0: [[0.0025, 0, 0], [0, 0.0025, 0], [0, 0, 0.0003]]
goal: [15.5, 2.5, 0.0]
planning:
  poses: 40
  delta: 1.0
  dfactor: 1
  horizon: 20
  seed: 0
  sampler:
    clearance: 0.4     # roadmap keeps 0.4 m beyond the radius: room for the 3-sigma ellipses
    connect_radius: 5.0
