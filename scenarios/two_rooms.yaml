# Infeasibility through eta: two 8 x 6 m rooms joined by a 1.2 m door.  Both landmarks are in
# room A near the start; the goal is in the far corner of room B, more than 9 m from any pose that
# sees a landmark, so every route arrives with a goal trace far above eta = 0.10 (about 0.5 on sampled roadmaps of 40 and 200 poses): no plan exists,
# and the reason is the belief, not the map (the battery, the horizon and the door all allow it).
#
#    6 +---------------+---------------+
#      |  lm_a1        |             g |
#      |               |               |
#      |     A        door      B      |
#      | s             |               |
#      |  lm_a2        |               |
#    0 +---------------+---------------+
#      0               8               16
name: two_rooms
map:
  boundary: [[0, 0], [16, 0], [16, 6], [0, 6]]
  obstacles:
    - {name: wall_south, polygon: [[7.9, 0], [8.1, 0], [8.1, 2.4], [7.9, 2.4]]}
    - {name: wall_north, polygon: [[7.9, 3.6], [8.1, 3.6], [8.1, 6], [7.9, 6]]}
robot:
  radius: 0.2
  speed: 0.5
  noise: {trans: 0.004, drift: 0.0003, turn: 0.002}
sensor: {range: 3.0, fov_deg: 270, range_std: 0.05, bearing_std_deg: 1.5}
landmarks:
  - {name: lm_a1, x: 1.5, y: 5.5}
  - {name: lm_a2, x: 2.5, y: 0.5}
belief:
  mu0: [1.0, 2.5, 0.0]
  sigma0: [[0.0025, 0, 0], [0, 0.0025, 0], [0, 0, 0.0003]]
goal: [15.0, 5.0, 0.0]
planning:
  poses: 40
  delta: 1.0
  dfactor: 1
  horizon: 60
  eta: 0.10
  seed: 0
  sampler: {step: 1.5, connect_radius: 3.0}
