# RoboSuite pick-place, all four objects (the standard benchmark goal), tamp feedback on
# the Ray node runtime. Target: >= 92% held out in 4 h; the run stops and resumes
# (`tamprl train recipes/robosuite/all.yaml --out RUN --resume`), its clock counting only
# the time it runs.
extends: can.yaml
domain:
  objects: all
train:
  rounds: 240
  time_budget_min: 240
