# The corridor of corridor.yaml at the paper's noise level: goal traces 0.1-0.2 (the paper's
# Table I: 0.11-0.21) and the paper's trace bound eta = 0.20 binds -- the shortest route ends
# above it, so the plan must pass the landmarks closely enough.  Same map, landmarks, start and
# goal; the odometry noise is 20x corridor.yaml's, the sensor noisier (0.2 m, 10 deg), the
# initial belief wider.  (corridor.yaml is tuned so that the belief never binds.)
extends: corridor.yaml
name: corridor_paper
robot:
  noise:
    trans: 0.08        # variance of delta_trans per metre [m^2/m]
    drift: 0.006       # variance of heading per metre [rad^2/m]
    turn: 0.04         # variance per squared radian turned
sensor:
  range_std: 0.2
  bearing_std_deg: 10
belief:
  sigma0: [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.001]]
planning:
  eta: 0.20
  seed: 6              # m = 40: shortest route 0.25, best 0.12 (at seed 0 eta binds from m = 100 on)
