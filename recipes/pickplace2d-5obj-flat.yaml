# Flat imitation baseline at 5 objects: one MLP from observation + LIDAR + goal to control.
extends: pickplace2d-2obj-flat.yaml
objects: 5
train:
  rounds: 60
  time_budget_min: 90
