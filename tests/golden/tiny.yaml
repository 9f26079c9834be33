# The compiler tests' tiny scenario (tests/test_compiler*.py): a 6 x 3 m room, one landmark, a
# hand-made 4-node roadmap (tests/golden/tiny_roadmap.json: s, wp1, wp2, g).
name: tiny
map:
  boundary: [[0, 0], [6, 0], [6, 3], [0, 3]]
robot:
  radius: 0.2
  speed: 0.5
  noise: {trans: 0.004, drift: 0.0015, turn: 0.01}
sensor: {range: 2.0, fov_deg: 270, range_std: 0.05, bearing_std_deg: 2.0}
landmarks:
  - {name: lm1, x: 3.0, y: 2.5}
belief:
  mu0: [0.5, 1.0, 0.0]
  sigma0: [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.002]]
goal: [5.5, 1.0, 0.0]
planning: {poses: 4, delta: 1.0, dfactor: 1.0, horizon: 20, seed: 0}
