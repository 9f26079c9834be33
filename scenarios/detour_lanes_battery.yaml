# detour_lanes with a battery: charge falls by d(charge)/dt = -k (c0 - charge) while moving
# (dFactor 1: one time unit per metre).  From 80 % the battery allows ln(81 / 21) / 0.019 = 71 m
# of driving: the spur (about 16.5 m) and the north loop are affordable.  detour_lanes_battery_low
# starts at 40 % and cannot afford the spur.
extends: detour_lanes.yaml
name: detour_lanes_battery
battery:
  charge: 80           # initial charge [%]
  k: 0.019             # discharge constant [1/time unit]
  c0: 101              # asymptote of the discharge law [%]
  threshold: 20        # battery_down below this charge [%]
