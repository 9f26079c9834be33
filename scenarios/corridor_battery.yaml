# The paper's battery experiment (Sec. IV, Table II) on the corridor of corridor.yaml: the same
# map, robot, sensor and landmarks, plus a battery that discharges by
# d(charge)/dt = -k (c0 - charge) while the robot moves; battery_down once charge < threshold.
# planning: dFactor 2 (2 m per time unit), Delta 1, trace bound eta 0.20 at the goal.
extends: corridor.yaml
name: corridor_battery
battery:
  charge: 80           # initial charge [%]
  k: 0.11              # discharge constant [1/time unit]
  c0: 101              # asymptote of the discharge law [%]
  threshold: 20        # battery_down below this charge [%]
planning:
  dfactor: 2
  delta: 1
  eta: 0.20
