# detour_lanes_battery from 40 % charge: the battery allows ln(81 / 61) / 0.019 = 14.9 m of
# driving, enough for the short lane (13.5 m, but its goal trace, about 0.28, breaks eta = 0.20)
# and not for the spur past `east` (about 16.5 m): no plan exists, and the reason is the
# combination of eta and battery.
extends: detour_lanes_battery.yaml
name: detour_lanes_battery_low
battery:
  charge: 40
