# detour_hall_battery from 40 % charge: the battery allows ln(81 / 61) / 0.016 = 17.7 m of driving,
# enough for the short lane (14 m, but its goal trace, about 0.7, breaks eta = 0.40) and not for
# the detour (21 m or more): no plan exists, and the reason is the combination of eta and battery.
extends: detour_hall_battery.yaml
name: detour_hall_battery_low
battery:
  charge: 40
