# Flat imitation baseline at 5 objects: one MLP from observation + LIDAR + goal to control.
extends: 2obj-flat.yaml
domain:
  objects: 5
  clearance: 0.2  # the same teacher as the other 5-object recipes
train:
  rounds: 60
  time_budget_min: 90
