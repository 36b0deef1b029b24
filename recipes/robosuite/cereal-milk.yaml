# RoboSuite pick-place, cereal and milk (the paper's hardest 2-object set), tamp feedback
# on the Ray node runtime: the can recipe's settings for two objects. Target: >= 95% held
# out in 2 h. The ablation's other arms extend this file and change only `feedback` or
# `policy.kind`.
extends: can.yaml
domain:
  objects: cereal,milk
train:
  rounds: 120
  time_budget_min: 120
