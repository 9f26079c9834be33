# corridor_battery.yaml with the battery at 40 %: the low-charge row of the battery experiment.
extends: corridor_battery.yaml
name: corridor_battery_low
battery:
  charge: 40
