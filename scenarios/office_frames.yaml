# The office of office.yaml (same map, 1 m doors, robot, noise and sensor) whose doors carry
# landmarks on their frames, as a real robot sees door jambs: a landmark at each jamb of every
# door, on the hallway face (doors A and E, the ones every route from room A to room E passes,
# also on the room face), 5 cm off the wall surface into the free space.  Why: office.yaml has no
# safe plan with the collision chance constraint (k = 3): its six landmarks leave the robot
# sigma 0.36 m at room A's door, where a 3-sigma ellipse needs sigma <= 0.1 m (a 1 m door,
# 0.3 m clearance beyond the 0.2 m radius).  With the frames the robot localises before each
# door.  eta 0.35 is this scenario's goal certainty; it does not bind (the optimum with no eta is
# the same plan).  Measured (2 cores shared with other jobs): `tmpgen solve office_frames -o D`
# VALID in 13.1 s end to end (ENHSP guided anytime, J 23.30 = 22.98 m + w 0.317, tr(Sigma_g)
# 0.317); `tmpgen simulate D --runs 1000`: 100 % arrive within eta, collision rate 0.001, mean
# arrival trace 0.245 = 0.77x planned.
extends: office
name: office_frames
landmarks:
  - {name: plant, x: 5.5, y: 1.0}          # room A
  - {name: printer, x: 4.0, y: 7.5}        # hallway, west
  - {name: board, x: 12.5, y: 7.5}         # hallway, east
  - {name: cabinet, x: 12.5, y: 4.5}       # room B
  - {name: lamp, x: 8.5, y: 13.5}          # room D
  - {name: poster, x: 12.0, y: 10.5}       # room E
  # door A (south wall, x 2.5-3.5): both jambs, room face and hallway face
  - {name: door_a_wr, x: 2.55, y: 5.85}
  - {name: door_a_er, x: 3.45, y: 5.85}
  - {name: door_a_wh, x: 2.55, y: 6.15}
  - {name: door_a_eh, x: 3.45, y: 6.15}
  # door E (north wall, x 14-15): both jambs, hallway face and room face
  - {name: door_e_wh, x: 14.05, y: 8.85}
  - {name: door_e_eh, x: 14.95, y: 8.85}
  - {name: door_e_wr, x: 14.05, y: 9.15}
  - {name: door_e_er, x: 14.95, y: 9.15}
  # doors B (x 10-11), C (x 16.5-17.5) south, D (x 4-5) north: both jambs, hallway face
  - {name: door_b_wh, x: 10.05, y: 6.15}
  - {name: door_b_eh, x: 10.95, y: 6.15}
  - {name: door_c_wh, x: 16.55, y: 6.15}
  - {name: door_c_eh, x: 17.45, y: 6.15}
  - {name: door_d_wh, x: 4.05, y: 8.85}
  - {name: door_d_eh, x: 4.95, y: 8.85}
planning:
  eta: 0.35           # goal certainty: the frame-localised route plans 0.317 (tmpgen solve office_frames)
