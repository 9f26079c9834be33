# The detour hall with a battery (the paper's Sec. IV experiment on an eta-binding map): charge
# falls by d(charge)/dt = -k (c0 - charge) while moving (dFactor 1: one time unit per metre).
# From 80 % the detour (about 21-23 m) is affordable: charge at the goal about 71 %, above the
# 20 % threshold; detour_hall_battery_low starts at 40 % and cannot afford it.
extends: detour_hall.yaml
name: detour_hall_battery
battery:
  charge: 80           # initial charge [%]
  k: 0.016             # discharge constant [1/time unit]
  c0: 101              # asymptote of the discharge law [%]
  threshold: 20        # battery_down below this charge [%]
