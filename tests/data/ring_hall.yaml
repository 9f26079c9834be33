name: ring_hall
map:
  boundary: [[0, 0], [20, 0], [20, 14], [0, 14]]
  obstacles:
    - {name: block, polygon: [[4.5, 4.5], [15.5, 4.5], [15.5, 9.5], [4.5, 9.5]]}
robot:
  radius: 0.2
  speed: 0.5
  noise: {trans: 0.004, drift: 0.0002, turn: 0.002}
sensor: {range: 3.0, fov_deg: 270, range_std: 0.05, bearing_std_deg: 2.0}
landmarks:
  - {name: west, x: 0.3, y: 7.0}
  - {name: north_w, x: 7.0, y: 13.7}
  - {name: north_e, x: 13.0, y: 13.7}
  - {name: east, x: 19.7, y: 7.0}
belief:
  mu0: [2.25, 2.25, 0.0]
  sigma0: [[0.0025, 0, 0], [0, 0.0025, 0], [0, 0, 0.0003]]
goal: [17.75, 2.25, 0.0]
planning:
  poses: 45
  delta: 1.0
  dfactor: 1
  horizon: 60
  eta: 5
  seed: 1
  sampler: {step: 2.0, connect_radius: 4.0, clearance: 0.9}
